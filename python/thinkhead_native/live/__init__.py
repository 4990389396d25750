"""Live speech input: audio chunks in, timed phones and face frames out, no transcript.

- `head`: `LiveHead`, the live phones pushed into a head's motion stream, and `run_live`;
- `evaluation`: the live phones and motion measured against forced alignment;
- ``python -m thinkhead_native.live`` (`__main__`): the command.

The phones come from `speech.recognise.LivePhones` (re-exported here). See docs/live.md.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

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


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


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
