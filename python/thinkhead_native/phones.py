"""The canonical phone set and the one table that maps every other phone set onto it.

Inside a database and the generator there is one phone set: CMU ARPAbet without
stress (39 phones) plus ``SIL`` for silence, as pocketsphinx uses it. Festival's
radio phone set (``pau``, ``ax``, ``dx``, ``el``, ``hv`` ...), TIMIT/HTK labels and
the SAMPA symbols of MBROLA ``.pho`` files are mapped here on the way in.

A phone the database never saw is replaced by the nearest phone of its viseme
class (the lips look alike), then of the neighbouring classes; never by silence.
"""

from __future__ import annotations

from .errors import InputError

SIL = "SIL"

ARPABET = (
    "AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG "
    "OW OY P R S SH T TH UH UW V W Y Z ZH"
).split()

#: The canonical phone set, SIL first; a phone's index here is its id in a database.
PHONES: tuple[str, ...] = (SIL, *ARPABET)
PHONE_ID = {p: i for i, p in enumerate(PHONES)}

VOWELS = frozenset("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())

# Symbols of other phone sets -> canonical. Keys are matched case-sensitively first
# (SAMPA distinguishes case), then lower-cased. ARPAbet itself maps to itself,
# with or without a stress digit.
_ALIASES = {
    # silence and non-speech, from Festival, HTK/TIMIT, pocketsphinx, MBROLA, Praat
    "pau": SIL, "sil": SIL, "sp": SIL, "h#": SIL, "#": SIL, "brth": SIL, "pause": SIL,
    "_": SIL, "": SIL, "<sil>": SIL, "+NSN+": SIL, "+SPN+": SIL, "+BREATH+": SIL,
    "+COUGH+": SIL, "+UM+": SIL, "+UH+": SIL, "[SIL]": SIL, "NSN": SIL, "SPN": SIL,
    "epi": SIL, "bcl": SIL, "dcl": SIL, "gcl": SIL, "pcl": SIL, "tcl": SIL, "kcl": SIL,
    # Festival radio / TIMIT allophones
    "ax": "AH", "axh": "AH", "ix": "IH", "ux": "UW", "axr": "ER", "dx": "D", "nx": "N",
    "el": "L", "em": "M", "en": "N", "eng": "NG", "hv": "HH", "q": "T",
    # SAMPA (MBROLA us1/us2/us3, espeak-ng's phoneme output)
    "@": "AH", "V": "AH", "{": "AE", "A": "AA", "A:": "AA", "O": "AO", "O:": "AO",
    "E": "EH", "I": "IH", "i": "IY", "i:": "IY", "U": "UH", "u": "UW", "u:": "UW",
    "3`": "ER", "@`": "ER", "3:": "ER", "r=": "ER", "aI": "AY", "aU": "AW", "OI": "OY",
    "eI": "EY", "@U": "OW", "oU": "OW", "tS": "CH", "dZ": "JH", "T": "TH", "D": "DH",
    "S": "SH", "Z": "ZH", "N": "NG", "h": "HH", "j": "Y", "r\\": "R", "r": "R",
    "b": "B", "d": "D", "f": "F", "g": "G", "k": "K", "l": "L", "m": "M", "n": "N",
    "p": "P", "s": "S", "t": "T", "v": "V", "w": "W", "z": "Z", "4": "D", "?": "T",
    "l=": "L", "n=": "N", "m=": "M", "e": "EH", "o": "OW", "a": "AA", "6": "AH",
}

# Viseme classes: phones whose lip shapes look alike, most typical first.
VISEME_CLASSES: dict[str, tuple[str, ...]] = {
    "silence": (SIL,),
    "bilabial": ("P", "B", "M"),
    "labiodental": ("F", "V"),
    "dental": ("TH", "DH"),
    "alveolar": ("T", "D", "N", "S", "Z", "L"),
    "postalveolar": ("SH", "ZH", "CH", "JH"),
    "velar": ("K", "G", "NG", "HH"),
    "rhotic": ("R", "ER"),
    "rounded": ("W", "UW", "UH", "OW", "OY", "AO", "AW"),
    "open": ("AA", "AH", "AE", "AY"),
    "spread": ("IY", "IH", "EY", "EH", "Y"),
}
VISEME_OF = {p: cls for cls, members in VISEME_CLASSES.items() for p in members}

# When a whole class is missing: the classes to try next, closest first.
_NEIGHBOUR_CLASSES = {
    "bilabial": ("labiodental", "alveolar"),
    "labiodental": ("bilabial", "dental"),
    "dental": ("alveolar", "labiodental"),
    "alveolar": ("dental", "postalveolar", "velar"),
    "postalveolar": ("alveolar", "rounded"),
    "velar": ("alveolar", "open"),
    "rhotic": ("rounded", "alveolar"),
    "rounded": ("rhotic", "open"),
    "open": ("spread", "rounded"),
    "spread": ("open", "alveolar"),
    "silence": (),
}

assert set(VISEME_OF) == set(PHONES), "every canonical phone needs a viseme class"


def canonical(symbol: str) -> str:
    """Map a phone symbol of any supported phone set to the canonical set.

    Raises InputError for a symbol no table knows.
    """
    s = symbol.strip()
    if s in _ALIASES:
        return _ALIASES[s]
    up = s.upper().rstrip("012")
    if up in PHONE_ID:
        return up
    low = s.lower()
    if low in _ALIASES:
        return _ALIASES[low]
    raise InputError(f"unknown phone {symbol!r} (not ARPAbet, Festival radio, TIMIT or SAMPA)")


def is_silence(phone: str) -> bool:
    return phone == SIL


def fallback_order(phone: str) -> list[str]:
    """Canonical phones to try in place of `phone`, closest first, `phone` itself first.

    Speech phones never fall back to silence.
    """
    cls = VISEME_OF[phone]
    order = [phone] + [p for p in VISEME_CLASSES[cls] if p != phone]
    for near in _NEIGHBOUR_CLASSES[cls]:
        order += [p for p in VISEME_CLASSES[near] if p not in order]
    if phone != SIL:
        order += [p for p in ARPABET if p not in order]
    return order


def substitute(phone: str, available) -> str:
    """The nearest phone to `phone` that is in `available` (a set of canonical phones)."""
    for cand in fallback_order(phone):
        if cand in available:
            return cand
    raise InputError(f"the database has no phone that can stand in for {phone!r}")
