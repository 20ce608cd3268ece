"""Phonemes to visemes to lower-face blendshape curves, with dominance-blended coarticulation.

The blending follows Cohen & Massaro (1993): each phoneme has a target pose and a dominance
function exp(-theta |t - c|) around its centre c; the face at time t is the dominance-weighted mean
of the targets. Visible articulation leads the sound, so centres sit `lead_s` before the acoustic
centre. Bilabials and labiodentals dominate strongly (the lips must close), vowels weakly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# Target poses per viseme on the 0-100 Faceshift scale; unlisted channels are 0.
VISEMES: dict[str, dict[str, float]] = {
    "sil": {"LipsTogether": 25, "MouthPress_L": 5, "MouthPress_R": 5},
    "PP": {"LipsTogether": 90, "MouthPress_L": 45, "MouthPress_R": 45, "ChinUpperRaise": 25},
    "FF": {"LipsLowerClose": 70, "LipsUpperUp_L": 25, "LipsUpperUp_R": 25, "JawOpen": 10},
    "TH": {"JawOpen": 22, "LipsLowerDown_L": 15, "LipsLowerDown_R": 15},
    "DD": {"JawOpen": 20, "LipsStretch_L": 12, "LipsStretch_R": 12},
    "kk": {"JawOpen": 28, "LipsStretch_L": 8, "LipsStretch_R": 8},
    "CH": {"LipsFunnel": 55, "LipsPucker": 25, "JawOpen": 15, "LipsUpperUp_L": 15, "LipsUpperUp_R": 15},
    "SS": {"JawOpen": 8, "LipsStretch_L": 28, "LipsStretch_R": 28, "MouthSmile_L": 12, "MouthSmile_R": 12},
    "RR": {"LipsPucker": 35, "LipsFunnel": 25, "JawOpen": 15},
    "nn": {"JawOpen": 15, "LipsTogether": 10},
    "aa": {"JawOpen": 70, "LipsLowerDown_L": 35, "LipsLowerDown_R": 35, "ChinLowerRaise": 5},
    "E": {"JawOpen": 40, "LipsStretch_L": 28, "LipsStretch_R": 28, "MouthSmile_L": 12, "MouthSmile_R": 12},
    "I": {"JawOpen": 22, "MouthSmile_L": 35, "MouthSmile_R": 35, "LipsStretch_L": 30, "LipsStretch_R": 30,
          "CheekSquint_L": 10, "CheekSquint_R": 10},
    "O": {"JawOpen": 48, "LipsFunnel": 55, "LipsPucker": 22},
    "U": {"LipsPucker": 75, "LipsFunnel": 35, "JawOpen": 14},
    "@": {"JawOpen": 30, "LipsLowerDown_L": 10, "LipsLowerDown_R": 10},
}

# How strongly each viseme holds its pose against its neighbours (alpha), and how fast it fades (theta, 1/s).
DOMINANCE: dict[str, tuple[float, float]] = {
    "sil": (0.6, 12.0), "PP": (3.0, 30.0), "FF": (2.2, 28.0), "TH": (1.0, 30.0), "DD": (0.8, 32.0),
    "kk": (0.6, 32.0), "CH": (1.6, 26.0), "SS": (1.2, 28.0), "RR": (1.0, 26.0), "nn": (0.7, 32.0),
    "aa": (1.0, 18.0), "E": (1.0, 20.0), "I": (1.0, 20.0), "O": (1.2, 18.0), "U": (1.4, 18.0), "@": (0.7, 22.0),
}

_CONSONANTS = [
    ("tS", "CH"), ("dZ", "CH"), ("S", "CH"), ("Z", "CH"), ("p", "PP"), ("b", "PP"), ("m", "PP"),
    ("f", "FF"), ("v", "FF"), ("T", "TH"), ("D", "TH"), ("t", "DD"), ("d", "DD"), ("l", "DD"),
    ("n", "nn"), ("N", "kk"), ("k", "kk"), ("g", "kk"), ("h", "@"), ("j", "I"), ("w", "U"), ("r", "RR"),
    ("s", "SS"), ("z", "SS"), ("x", "kk"), ("?", "sil"),
]
_VOWELS = [
    ("aI", "aa"), ("aU", "aa"), ("a", "aa"), ("A", "aa"), ("V", "aa"), ("0", "O"), ("O", "O"), ("o", "O"),
    ("eI", "E"), ("e", "E"), ("E", "E"), ("3", "@"), ("@", "@"), ("i", "I"), ("I", "I"), ("u", "U"), ("U", "U"),
]


STRESS_MARKS = "'\",%="  # what eSpeak writes before a mnemonic


def renamed(phoneme: str, rename: dict[str, str] | None) -> str:
    """The eSpeak phoneme with its mnemonic (after its stress marks) renamed by `rename` where listed."""
    bare = phoneme.lstrip(STRESS_MARKS)
    return phoneme[: len(phoneme) - len(bare)] + (rename or {}).get(bare, bare)


def viseme_of(phoneme: str) -> str:
    """Viseme class of an eSpeak phoneme mnemonic (stress marks ignored)."""
    p = phoneme.lstrip(STRESS_MARKS).rstrip(":;")
    if not p or p.startswith("_"):
        return "sil"
    for prefix, vis in _CONSONANTS + _VOWELS:
        if p.startswith(prefix):
            return vis
    return "@"


def is_stressed(phoneme: str) -> bool:
    """Whether eSpeak marked the phoneme with primary stress."""
    return phoneme.startswith("'")


@dataclass(frozen=True)
class Segment:
    """A phoneme occupying [start, end) seconds of the speech track."""

    name: str
    start: float
    end: float


def targets_matrix(channel_names: list[str]) -> tuple[list[str], np.ndarray]:
    """Viseme names and their target poses as a (visemes, channels) array over `channel_names`."""
    order = list(VISEMES)
    col = {n: i for i, n in enumerate(channel_names)}
    mat = np.zeros((len(order), len(channel_names)), np.float32)
    for r, vis in enumerate(order):
        for ch, value in VISEMES[vis].items():
            if ch in col:
                mat[r, col[ch]] = value
    return order, mat


def coarticulate(segments: list[Segment], times: np.ndarray, channel_names: list[str], lead_s: float = 0.04,
                 gain: float = 1.0) -> np.ndarray:
    """Blendshape curves (len(times), channels) for the speech segments, 0-100."""
    order, mat = targets_matrix(channel_names)
    rest = mat[order.index("sil")]
    if not segments:
        return np.tile(rest, (len(times), 1))
    vis_idx = np.array([order.index(viseme_of(s.name)) for s in segments])
    centre = np.array([(s.start + s.end) / 2 for s in segments]) - lead_s
    alpha = np.array([DOMINANCE[order[v]][0] for v in vis_idx])
    theta = np.array([DOMINANCE[order[v]][1] for v in vis_idx])
    # weights: (times, segments); evaluate only near each segment to stay O(T * k)
    out = np.empty((len(times), len(channel_names)), np.float32)
    block = 2048
    base_w = 1e-3  # the rest pose holds in long silences
    for lo in range(0, len(times), block):
        t = times[lo:lo + block, None]
        w = alpha[None, :] * np.exp(-theta[None, :] * np.abs(t - centre[None, :]))
        num = w @ mat[vis_idx] + base_w * rest[None, :]
        den = w.sum(axis=1, keepdims=True) + base_w
        out[lo:lo + block] = num / den
    speech_active = out - rest[None, :]
    return np.clip(rest[None, :] + gain * speech_active, 0, 100)
