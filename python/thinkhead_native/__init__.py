"""thinkhead-native: text to a talking face (speech plus 3D face motion), C++ core.

    from thinkhead_native import TalkingHead
    with TalkingHead() as head:                    # shipped database, Festival kept warm
        utt = head.say("Bin blue at f two now.")
        head.write_video(utt, "hello.mp4")

This module only re-exports the public API; the work is done in the submodules and the
C++ extension `_core`. Nothing imported here loads a windowing toolkit, GL or mediapipe.
"""

from .errors import InputError, ThinkheadError, ToolError
from .head import TalkingHead, Utterance
from .motion.database import MotionDatabase
from .motion.generator import Generator, GeneratorOptions, Motion
from .motion.resample import spline_at_times, spline_resample
from .speech.timing import PhoneTiming, read_timing
from .version import __version__

__all__ = [
    "Generator",
    "GeneratorOptions",
    "InputError",
    "Motion",
    "MotionDatabase",
    "PhoneTiming",
    "TalkingHead",
    "ThinkheadError",
    "ToolError",
    "Utterance",
    "read_timing",
    "spline_at_times",
    "spline_resample",
    "__version__",
]
