"""Synthetic speech and the lower-face curves the simulator's visemes give it, with no rig: the corpus networks are
pretrained on (training/pretrain.py). Languages are declared in capture/data/corpus.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from dag import yamlio

from .. import channels as C
from .performer import read_aloud
from .script import script
from .speech import Voice
from .visemes import Segment, coarticulate

CORPUS = Path(__file__).resolve().parents[1] / "data" / "corpus.yaml"
TAKE_SECONDS = 45.0  # each corpus take, like the simulator's
FPS = 30.0
LEAD_S = 0.04  # the mouth's lead on the sound, as the simulated performers' (35-45 ms)


@dataclass(frozen=True)
class CorpusTake:
    """One corpus take: mono speech in [-1, 1] at `rate`, and (frames at 30 FPS, 51) Faceshift curves, 0-100, of
    which only the lower face (`recorded`) is driven by the speech."""

    name: str
    audio: np.ndarray
    rate: int
    curves: np.ndarray
    recorded: np.ndarray
    text: tuple[str, ...]  # what was read, sentence by sentence


@lru_cache(maxsize=1)
def languages() -> dict[str, dict]:
    """The declared languages (capture/data/corpus.yaml)."""
    return yamlio.load_file(CORPUS, "corpus.yaml")


def check_language(name: object, where: str) -> str:
    """The language name; ValueError in one line naming `where` when it is not declared (or 'mix')."""
    known = list(languages())
    if name != "mix" and name not in known:
        raise ValueError(f"{where}: {name!r} is not a corpus language ({', '.join(known)} or mix: them in turn)")
    return str(name)


def language_of(language: str, index: int) -> str:
    """The language of take `index`: `language`, or with 'mix' the declared ones in turn."""
    known = list(languages())
    return known[index % len(known)] if language == "mix" else language


def _sentences(spec: dict, rng: np.random.Generator, index: int, batch: int, seed: str) -> list[str]:
    """The next sentences of a take: the simulator's grammar (its script for take `index`, batch `batch`), or one
    random sentence of the language's words."""
    if spec.get("script") == "simulator":
        return script("corpus", index * 1000 + batch, seed, 4)
    return ["".join(rng.choice(spec["words"], size=int(rng.integers(3, 9)))) + "。"]


def _speech(spec: dict, index: int, turn: int, seed: int) -> tuple[np.ndarray, int, list[Segment], list[str]]:
    """About TAKE_SECONDS of the language's sentences with pauses, in its voice number `turn` (in turn)."""
    rng = np.random.default_rng([seed, index])
    voice = Voice(*spec["voices"][turn % len(spec["voices"])])
    return read_aloud(lambda batch: _sentences(spec, rng, index, batch, f"corpus:{seed}"), voice, TAKE_SECONDS, rng,
                      spec.get("phonemes"))


def corpus_take(language: str, index: int, seed: int) -> CorpusTake:
    """Take `index` of the corpus in `language` (a declared one, or 'mix'), the same for the same arguments."""
    lang = language_of(language, index)
    turn = index // len(languages()) if language == "mix" else index  # this language's takes so far
    audio, rate, segments, text = _speech(languages()[lang], index, turn, seed)
    lower = C.region_names("lower")
    n = int(len(audio) / rate * FPS)
    curves = np.zeros((n, len(C.names())), np.float32)
    idx = [C.index_of(name) for name in lower]
    curves[:, idx] = coarticulate(segments, np.arange(n) / FPS, lower, lead_s=LEAD_S)
    recorded = np.zeros(len(C.names()), bool)
    recorded[idx] = True
    return CorpusTake(f"{lang}-{index:03d}", audio.astype(np.float32) / 32768.0, int(rate), curves, recorded, tuple(text))
