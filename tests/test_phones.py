import pytest

from thinkhead_native import phones
from thinkhead_native.errors import InputError


@pytest.mark.parametrize(
    "sym, want",
    [
        ("pau", "SIL"),
        ("ax", "AH"),
        ("dx", "D"),
        ("hv", "HH"),
        ("el", "L"),
        ("AY1", "AY"),
        ("aa", "AA"),
        ("sil", "SIL"),
        ("T", "T"),
        ("t", "T"),
        ("N", "N"),
        ("S", "S"),
        ("Z", "Z"),
        ("D", "D"),
        ("+NSN+", "SIL"),
        ("SIL", "SIL"),
    ],
)
def test_canonical(sym, want):
    assert phones.canonical(sym) == want


@pytest.mark.parametrize(
    "sym, want",
    [("{", "AE"), ("tS", "CH"), ("_", "SIL"), ("T", "TH"), ("t", "T"), ("N", "NG"), ("n", "N"), ("@U", "OW")],
)
def test_sampa(sym, want):
    assert phones.canonical(sym, "sampa") == want


def test_every_canonical_phone_maps_to_itself():
    for p in phones.PHONES:
        assert phones.canonical(p) == p
        assert phones.canonical(p.lower()) == p


def test_unknown_phone_is_an_input_error():
    with pytest.raises(InputError, match="unknown phone 'xq'"):
        phones.canonical("xq")


def test_every_speech_phone_falls_back_to_speech_not_silence():
    for p in phones.ARPABET:
        order = phones.fallback_order(p)
        assert order[0] == p
        assert "SIL" not in order
        assert set(order) == set(phones.ARPABET)


def test_substitute_prefers_same_viseme_class():
    assert phones.substitute("ZH", {"SH", "AA", "SIL"}) == "SH"
    assert phones.substitute("B", {"M", "AA"}) == "M"
    assert phones.substitute("B", {"SIL", "AA"}) == "AA"
