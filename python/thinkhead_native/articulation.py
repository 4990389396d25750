"""Articulatory features of the 40 canonical phones and a graded distance between them.

    articulation.FEATURES["B"]            # Features(kind="consonant", place="bilabial", manner="stop", ...)
    articulation.distance("B", "P")       # 0.03: they differ only in voicing
    articulation.distance("B", "AA")      # 0.53: a lip closure against an open vowel
    articulation.DISTANCE                 # (40, 40) float32, by phone id (phones.PHONES order)

Where the viseme classes (phones.VISEME_CLASSES) say only "same" or "different", this says how
different: the ground of the generator's graded phonetic-context cost (a near neighbour costs
less than a far one): CONTEXT_DISTANCE is the table it passes to the C++ cost
(GeneratorOptions.context_cost "graded", docs/generator.md).

Every phone has:

- kind: "silence", "consonant" or "vowel" (phones.VOWELS);
- place (consonants): bilabial, labiodental, dental, alveolar, postalveolar, palatal, velar or
  glottal (W is labial-velar: velar place with full lip rounding); vowels and SIL have none and
  take a dorsal position between palatal (front) and velar (back) from their frontness;
- manner: stop, nasal, affricate, fricative, lateral, approximant, vowel or silence, placed on
  one scale of constriction (0 closure .. 1 vowel); nasality is its own feature;
- voiced;
- lip contact, from the place: 1 for the bilabials' closure, 0.6 for the labiodentals' lip on
  the teeth, 0 otherwise;
- rounding (0 spread or neutral lips .. 1 fully rounded), openness (0 closed jaw and lips .. 1
  open; the inverse of vowel height) and frontness (0 back .. 1 front tongue; 0.5, neutral, for
  consonants whose tongue body follows their neighbours), each in [0, 1];
- for the diphthongs (AW AY EY OW OY), the rounding, openness and frontness where they end.

The distance is a weighted mean of the absolute differences of these features (each scaled to
[0, 1]), so it is 0 on the diagonal, symmetric, in [0, 1] and a metric (a weighted L1 distance
between distinct feature vectors). The weights favour what the face shows: lip rounding,
openness and place (lips, teeth, tongue tip) over voicing and nasality, which the face barely
shows; a diphthong's end counts half as much as its start. Silence differs from every speech
phone by the silence feature; its lips are at rest (slightly open, unrounded).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import phones
from .errors import InputError

#: Places of articulation, lips to glottis, with their position on one scale.
PLACES = {
    "bilabial": 0.0,
    "labiodental": 0.1,
    "dental": 0.25,
    "alveolar": 0.4,
    "postalveolar": 0.5,
    "palatal": 0.65,
    "velar": 0.85,
    "glottal": 1.0,
}
#: Manners of articulation with their degree of constriction (0 full closure .. 1 vowel).
MANNERS = {
    "stop": 0.0,
    "nasal": 0.0,
    "affricate": 0.15,
    "fricative": 0.3,
    "lateral": 0.55,
    "approximant": 0.65,
    "vowel": 1.0,
    "silence": 0.8,
}
KINDS = ("silence", "consonant", "vowel")


@dataclass(frozen=True)
class Features:
    phone: str
    kind: str  # one of KINDS
    place: str | None  # consonants: one of PLACES; vowels and SIL: None
    manner: str  # one of MANNERS
    voiced: bool
    rounding: float  # 0 spread / neutral lips .. 1 fully rounded
    openness: float  # 0 closed .. 1 open (vowels: the inverse of height)
    frontness: float  # 0 back .. 1 front tongue body
    end: tuple[float, float, float] | None = None  # diphthongs: (rounding, openness, frontness) at the end

    @property
    def nasal(self) -> bool:
        return self.manner == "nasal"

    @property
    def place_position(self) -> float:
        """Place on the lips-to-glottis scale; vowels and silence: dorsal, palatal (front) to velar (back)."""
        if self.place is not None:
            return PLACES[self.place]
        return PLACES["palatal"] + (PLACES["velar"] - PLACES["palatal"]) * (1.0 - self.frontness)


def _c(phone, place, manner, voiced, rounding=0.0, openness=0.0, frontness=0.5):
    return Features(phone, "consonant", place, manner, voiced, rounding, openness, frontness)


def _v(phone, rounding, openness, frontness, end=None):
    return Features(phone, "vowel", None, "vowel", True, rounding, openness, frontness, end)


_TABLE = (
    Features(phones.SIL, "silence", None, "silence", False, 0.0, 0.1, 0.5),
    # Stops and nasals: closed jaw, place from the lips back.
    _c("P", "bilabial", "stop", False),
    _c("B", "bilabial", "stop", True),
    _c("M", "bilabial", "nasal", True),
    _c("T", "alveolar", "stop", False),
    _c("D", "alveolar", "stop", True),
    _c("N", "alveolar", "nasal", True),
    _c("K", "velar", "stop", False),
    _c("G", "velar", "stop", True),
    _c("NG", "velar", "nasal", True),
    # Fricatives and affricates; the postalveolars are made with the lips somewhat rounded.
    _c("F", "labiodental", "fricative", False, openness=0.05),
    _c("V", "labiodental", "fricative", True, openness=0.05),
    _c("TH", "dental", "fricative", False, openness=0.1),
    _c("DH", "dental", "fricative", True, openness=0.1),
    _c("S", "alveolar", "fricative", False),
    _c("Z", "alveolar", "fricative", True),
    _c("SH", "postalveolar", "fricative", False, rounding=0.4, openness=0.05),
    _c("ZH", "postalveolar", "fricative", True, rounding=0.4, openness=0.05),
    _c("CH", "postalveolar", "affricate", False, rounding=0.4, openness=0.05),
    _c("JH", "postalveolar", "affricate", True, rounding=0.4, openness=0.05),
    # HH takes the shape of the vowel after it: mid open, neutral.
    _c("HH", "glottal", "fricative", False, openness=0.5),
    # Approximants.
    _c("L", "alveolar", "lateral", True, openness=0.3, frontness=0.6),
    _c("R", "postalveolar", "approximant", True, rounding=0.5, openness=0.25, frontness=0.4),
    _c("W", "velar", "approximant", True, rounding=1.0, openness=0.15, frontness=0.1),
    _c("Y", "palatal", "approximant", True, openness=0.15, frontness=1.0),
    # Monophthongs (General American), openness the inverse of height.
    _v("IY", 0.0, 0.0, 1.0),
    _v("IH", 0.0, 0.2, 0.85),
    _v("EH", 0.0, 0.55, 0.8),
    _v("AE", 0.0, 0.85, 0.75),
    _v("AA", 0.0, 1.0, 0.2),
    _v("AH", 0.0, 0.6, 0.5),
    _v("AO", 0.7, 0.7, 0.1),
    _v("ER", 0.5, 0.45, 0.5),
    _v("UH", 0.7, 0.2, 0.2),
    _v("UW", 1.0, 0.0, 0.1),
    # Diphthongs: where they start, and (end) where they glide to.
    _v("EY", 0.0, 0.35, 0.9, end=(0.0, 0.05, 1.0)),
    _v("AY", 0.0, 1.0, 0.3, end=(0.0, 0.15, 0.9)),
    _v("OY", 0.7, 0.7, 0.1, end=(0.0, 0.15, 0.9)),
    _v("AW", 0.0, 1.0, 0.3, end=(0.9, 0.15, 0.1)),
    _v("OW", 0.8, 0.35, 0.1, end=(1.0, 0.1, 0.1)),
)
#: The features of every canonical phone.
FEATURES: dict[str, Features] = {f.phone: f for f in _TABLE}
assert set(FEATURES) == set(phones.PHONES) and len(_TABLE) == len(phones.PHONES), (
    "every canonical phone needs articulatory features, once"
)

#: The dimensions of `feature_vector` and their weights in the distance.
DIMENSIONS = (
    "silence",
    "lip_contact",
    "place",
    "constriction",
    "nasal",
    "voiced",
    "rounding",
    "openness",
    "frontness",
    "end_rounding",
    "end_openness",
    "end_frontness",
)
WEIGHTS = np.array([2.0, 2.0, 1.5, 1.5, 0.5, 0.5, 2.0, 2.0, 1.0, 1.0, 1.0, 0.5])
#: How much of the lips a place closes (the most visible of consonant gestures).
LIP_CONTACT: dict[str | None, float] = {"bilabial": 1.0, "labiodental": 0.6}  # place None: vowels, SIL


def feature_vector(phone: str) -> np.ndarray:
    """(len(DIMENSIONS),) float64 in [0, 1]: the numeric features of a canonical phone."""
    f = features(phone)
    end = f.end if f.end is not None else (f.rounding, f.openness, f.frontness)
    return np.array(
        [
            f.kind == "silence",
            LIP_CONTACT.get(f.place, 0.0),
            f.place_position,
            MANNERS[f.manner],
            f.nasal,
            f.voiced,
            f.rounding,
            f.openness,
            f.frontness,
            *end,
        ],
        np.float64,
    )


def features(phone: str) -> Features:
    """The articulatory features of a canonical phone (phones.PHONES)."""
    try:
        return FEATURES[phone]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown phone {phone!r} (expected a canonical phone: ARPAbet without stress or SIL)"
        ) from None


def _distance_matrix() -> np.ndarray:
    vecs = np.stack([feature_vector(p) for p in phones.PHONES])
    diff = np.abs(vecs[:, None, :] - vecs[None, :, :])
    return (diff @ WEIGHTS / WEIGHTS.sum()).astype(np.float32)


#: (40, 40) float32: the distance between phone ids (phones.PHONES order).
DISTANCE = _distance_matrix()
DISTANCE.setflags(write=False)


def distance(a: str, b: str) -> float:
    """The graded articulatory distance between two canonical phones, in [0, 1]."""
    features(a), features(b)
    return float(DISTANCE[phones.PHONE_ID[a], phones.PHONE_ID[b]])


def nearest(phone: str, n: int = 5) -> list[tuple[str, float]]:
    """The n phones nearest `phone` (itself left out), nearest first, with their distances."""
    row = DISTANCE[phones.PHONE_ID[features(phone).phone]]
    order = [i for i in np.argsort(row, kind="stable") if phones.PHONES[i] != phone]
    return [(phones.PHONES[i], float(row[i])) for i in order[:n]]


#: The distance at and beyond which the graded context cost counts a neighbour as a full
#: mismatch (chosen by measurement: docs/evaluation.md, "A graded context cost").
CONTEXT_SATURATION = 0.3


def context_distance(saturation: float = CONTEXT_SATURATION) -> np.ndarray:
    """(40, 40) float32 in [0, 1]: min(1, DISTANCE / saturation), the graded context cost's table."""
    if not saturation > 0:
        raise InputError(f"the context saturation must be > 0, got {saturation!r}")
    return np.minimum(1.0, DISTANCE.astype(np.float64) / saturation).astype(np.float32)


#: The generator's graded context table (context_distance at CONTEXT_SATURATION), by phone id:
#: row the target's neighbour, column the candidate's source neighbour.
CONTEXT_DISTANCE = context_distance()
CONTEXT_DISTANCE.setflags(write=False)
