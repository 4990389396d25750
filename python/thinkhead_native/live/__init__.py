"""Live speech input: audio chunks in, timed phones and face frames out, no transcript.

- `head`: `LiveHead`, the live phones pushed into a head's motion stream, and `run_live`;
- `evaluation`: the live phones and motion measured against forced alignment;
- ``python -m thinkhead_native.live`` (`__main__`): the command.

The phones come from `speech.recognise.LivePhones` (re-exported here). See docs/live.md.
"""

from ..speech.recognise import LivePhones, as_int16
from .evaluation import agreement, evaluate, frame_labels, pearson_common, phone_error_rate
from .head import LiveHead, LiveStats, run_live

__all__ = ["LiveHead", "LivePhones", "LiveStats", "agreement", "as_int16", "evaluate", "frame_labels",
           "pearson_common", "phone_error_rate", "run_live"]
