"""Live speech input: audio chunks in, timed phones and face frames out, no transcript.

- `head`: `LiveHead`, the live phones pushed into a head's motion stream, and `run_live`;
- `evaluation`: the live phones and motion measured against forced alignment;
- ``python -m thinkhead_native.live`` (`__main__`): the command.

The phones come from `speech.recognise.LivePhones` (re-exported here). See docs/live.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from ..speech.recognise import LivePhones, as_int16
    from .evaluation import agreement, evaluate, frame_labels, pearson_common, phone_error_rate
    from .head import LiveHead, LiveStats, run_live

# Loaded on first use (PEP 562): `python -m thinkhead_native.live` then reaches its `main_guard`
# before numpy, scipy and the C++ core are imported (Ctrl-C while they load is one line).
_LAZY = {
    "LivePhones": "..speech.recognise",
    "as_int16": "..speech.recognise",
    "agreement": ".evaluation",
    "evaluate": ".evaluation",
    "frame_labels": ".evaluation",
    "pearson_common": ".evaluation",
    "phone_error_rate": ".evaluation",
    "LiveHead": ".head",
    "LiveStats": ".head",
    "run_live": ".head",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = [
    "LiveHead",
    "LivePhones",
    "LiveStats",
    "agreement",
    "as_int16",
    "evaluate",
    "frame_labels",
    "pearson_common",
    "phone_error_rate",
    "run_live",
]
