"""thinkhead-native: text to a talking face (speech plus 3D face motion), C++ core.

    from thinkhead_native import TalkingHead
    with TalkingHead() as head:                    # shipped database, Festival kept warm
        utt = head.say("Bin blue at f two now.")
        head.write_video(utt, "hello.mp4")

This module only re-exports the public API; the work is done in the submodules and the
C++ extension `_core`. Nothing imported here loads a windowing toolkit, GL or mediapipe.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import InputError, ThinkheadError, ToolError, UsageError
from .lazy import lazy_exports
from .version import __version__

# The rest is loaded on first use (PEP 562), so that `python -m thinkhead_native.<command>`
# reaches the command's `main_guard` before numpy, scipy and the C++ core are imported (a
# Ctrl-C while they load is then one line, not a traceback).
_LAZY = {
    "TalkingHead": ".head",
    "Utterance": ".head",
    "MotionDatabase": ".motion.database",
    "Generator": ".motion.generator",
    "GeneratorOptions": ".motion.generator",
    "Motion": ".motion.generator",
    "spline_at_times": ".motion.resample",
    "spline_resample": ".motion.resample",
    "PhoneTiming": ".speech.timing",
    "read_timing": ".speech.timing",
}

if TYPE_CHECKING:
    from .head import TalkingHead, Utterance
    from .motion.database import MotionDatabase
    from .motion.generator import Generator, GeneratorOptions, Motion
    from .motion.resample import spline_at_times, spline_resample
    from .speech.timing import PhoneTiming, read_timing


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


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
    "UsageError",
    "Utterance",
    "read_timing",
    "spline_at_times",
    "spline_resample",
    "__version__",
]
