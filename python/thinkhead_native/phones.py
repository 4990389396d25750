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
    "AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG OW OY P R S SH T TH UH UW V W Y Z ZH"
).split()

#: The canonical phone set, SIL first; a phone's index here is its id in a database.
PHONES: tuple[str, ...] = (SIL, *ARPABET)
PHONE_ID = {p: i for i, p in enumerate(PHONES)}

VOWELS = frozenset("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())

# Symbols of other phone sets -> canonical, matched lower-cased after ARPAbet itself:
# silence and non-speech (Festival, HTK/TIMIT, pocketsphinx, MBROLA, Praat), and the
# allophones of Festival's radio phone set and TIMIT.
_ALIASES = {
    "pau": SIL,
    "sil": SIL,
    "sp": SIL,
    "h#": SIL,
    "#": SIL,
    "brth": SIL,
    "pause": SIL,
    "_": SIL,
    "": SIL,
    "<sil>": SIL,
    "+nsn+": SIL,
    "+spn+": SIL,
    "+breath+": SIL,
    "+cough+": SIL,
    "+um+": SIL,
    "+uh+": SIL,
    "[sil]": SIL,
    "nsn": SIL,
    "spn": SIL,
    "epi": SIL,
    "bcl": SIL,
    "dcl": SIL,
    "gcl": SIL,
    "pcl": SIL,
    "tcl": SIL,
    "kcl": SIL,
    "ax": "AH",
    "axh": "AH",
    "ix": "IH",
    "ux": "UW",
    "axr": "ER",
    "dx": "D",
    "nx": "N",
    "el": "L",
    "em": "M",
    "en": "N",
    "eng": "NG",
    "hv": "HH",
    "q": "T",
    # MOCHA-TIMIT (British, MRPA-like) labels that do not clash with ARPAbet; MOCHA's "uh"
    # (the STRUT vowel) stays ARPAbet UH.
    "breath": SIL,
    "@": "AH",
    "@@": "ER",
    "ii": "IY",
    "uu": "UW",
    "oo": "AO",
    "ou": "OW",
    "@u": "OW",
    "ei": "EY",
    "ai": "AY",
    "oi": "OY",
    "au": "AW",
    "i@": "IH",
    "e@": "EH",
    "u@": "UH",
    "a": "AE",
    "e": "EH",
    "i": "IH",
    "o": "AA",
    "u": "UH",
    "h": "HH",
}

# SAMPA (MBROLA us1/us2/us3 .pho files, espeak-ng): case-sensitive, and it clashes with
# ARPAbet ("T" is TH in SAMPA, T in ARPAbet), so it is used only when asked for.
_SAMPA = {
    "_": SIL,
    "#": SIL,
    "@": "AH",
    "V": "AH",
    "{": "AE",
    "A": "AA",
    "A:": "AA",
    "O": "AO",
    "O:": "AO",
    "E": "EH",
    "I": "IH",
    "i": "IY",
    "i:": "IY",
    "U": "UH",
    "u": "UW",
    "u:": "UW",
    "3`": "ER",
    "@`": "ER",
    "3:": "ER",
    "r=": "ER",
    "aI": "AY",
    "aU": "AW",
    "OI": "OY",
    "eI": "EY",
    "@U": "OW",
    "oU": "OW",
    "tS": "CH",
    "dZ": "JH",
    "T": "TH",
    "D": "DH",
    "S": "SH",
    "Z": "ZH",
    "N": "NG",
    "h": "HH",
    "j": "Y",
    "r\\": "R",
    "r": "R",
    "b": "B",
    "d": "D",
    "f": "F",
    "g": "G",
    "k": "K",
    "l": "L",
    "m": "M",
    "n": "N",
    "p": "P",
    "s": "S",
    "t": "T",
    "v": "V",
    "w": "W",
    "z": "Z",
    "4": "D",
    "?": "T",
    "l=": "L",
    "n=": "N",
    "m=": "M",
    "e": "EH",
    "o": "OW",
    "a": "AA",
    "6": "AH",
}

PHONE_SETS = ("arpabet", "sampa")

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

#: The viseme class (its index in VISEME_CLASSES) of every phone id: the table the generator's
#: context cost compares (C++ and numpy alike).
VISEME_CLASS_IDS: tuple[int, ...] = tuple(list(VISEME_CLASSES).index(VISEME_OF[p]) for p in PHONES)


def canonical(symbol: str, phoneset: str = "arpabet") -> str:
    """Map a phone symbol to the canonical set.

    phoneset "arpabet" (default) takes CMU ARPAbet with or without stress digits, in either
    case, Festival's radio phone set, TIMIT/HTK labels and silence marks; "sampa" takes the
    case-sensitive SAMPA of MBROLA and espeak-ng. Raises InputError for a symbol neither knows.
    """
    s = symbol.strip()
    if phoneset == "sampa":
        if s in _SAMPA:
            return _SAMPA[s]
        raise InputError(f"unknown SAMPA phone {symbol!r}")
    if phoneset != "arpabet":
        raise InputError(f"unknown phone set {phoneset!r}; choose one of {', '.join(PHONE_SETS)}")
    up = s.upper().rstrip("012")
    if up in PHONE_ID:
        return up
    low = s.lower()
    if low in _ALIASES:
        return _ALIASES[low]
    raise InputError(f"unknown phone {symbol!r} (not ARPAbet, Festival radio or TIMIT)")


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
