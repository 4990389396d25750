"""Timed phones as the generator and the learned model take them: canonical ids and boundaries,
checked, with one-line errors naming the phone."""

from __future__ import annotations

import math

import numpy as np

from .. import phones
from ..errors import InputError

CONTIGUITY_TOLERANCE_S = 1e-3


def phone_id(symbol, i: int) -> int:
    """The canonical phone id of phone `i`'s symbol (any phone set `phones.canonical` maps), or an
    InputError naming the phone's position."""
    if not isinstance(symbol, str):
        raise InputError(f"phone {i}: expected a phone name, got {symbol!r}")
    if symbol in phones.PHONE_ID:
        return phones.PHONE_ID[symbol]
    try:
        return phones.PHONE_ID[phones.canonical(symbol)]
    except InputError:
        raise InputError(
            f"phone {i}: unknown phone {symbol!r} (expected a canonical phone: ARPAbet without stress or SIL)"
        ) from None


def parse_timing(timing) -> tuple[np.ndarray, np.ndarray]:
    """Validate [(phone, start_s, end_s), ...] -> (ids uint8 (N,), boundaries float64 (N+1,))."""
    try:
        items = list(timing)
    except TypeError:
        raise InputError("the phone timing must be a sequence of (phone, start_s, end_s)") from None
    if not items:
        raise InputError("the phone sequence is empty")
    ids = np.empty(len(items), np.uint8)
    starts = np.empty(len(items))
    ends = np.empty(len(items))
    for i, item in enumerate(items):
        try:
            ph, a, b = item
            a, b = float(a), float(b)
        except (TypeError, ValueError):
            raise InputError(f"phone {i}: expected (phone, start_s, end_s), got {item!r}") from None
        ids[i] = phone_id(ph, i)
        name = phones.PHONES[ids[i]]
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError(f"phone {i} ({name}): start and end must be finite numbers, got {a}, {b}")
        if not b > a:
            raise InputError(
                f"phone {i} ({name}): ends at {b:.4f} s, not after its start {a:.4f} s (times must increase)"
            )
        if i == 0 and a < 0:
            raise InputError(f"phone 0 ({name}): starts at {a:.4f} s, before time 0")
        if i > 0 and abs(a - ends[i - 1]) > CONTIGUITY_TOLERANCE_S:
            raise InputError(
                f"phone {i} ({name}) starts at {a:.4f} s but phone {i - 1} ends at "
                f"{ends[i - 1]:.4f} s (phones must be contiguous and in time order)"
            )
        starts[i], ends[i] = a, b
    bounds = np.append(starts, ends[-1])
    bad = np.flatnonzero(np.diff(bounds) <= 0)
    if len(bad):
        i = int(bad[0])
        raise InputError(
            f"phone {i} ({phones.PHONES[ids[i]]}): has no duration after joining its neighbours (times must increase)"
        )
    return ids, bounds
