"""Scripts for the synthetic performer: sentences from a small grammar over a shipped word list."""

from __future__ import annotations

import random
from functools import lru_cache
from pathlib import Path

from dag import yamlio

WORDS = Path(__file__).resolve().parents[1] / "data" / "words.yaml"

TEMPLATES = (
    "{det} {adj} {noun} {verb_past} {det} {noun} {time}.",
    "{name} {verb_past} {det} {adj} {noun} {prep} {det} {noun}.",
    "{question} did {det} {noun} {verb_base} so {adv}?",
    "{det} {noun} {verb_intr} {adv}, and {name} {verb_past} {det} {noun}.",
    "{time}, {name} {verb_intr} {prep} {det} {adj} {noun}.",
    "I think {det} {adj} {noun} {verb_intr} {prep} {det} {noun}!",
    "{name} and {name2} {verb_past} {det} {noun} {adv}.",
    "nobody {verb_past} {det} {adj} {noun}, not even {name}.",
)


@lru_cache(maxsize=1)
def _words() -> dict[str, list[str]]:
    return yamlio.load_file(WORDS, "words.yaml")


def _base(verb_past: str) -> str:
    irregular = {"found": "find", "fixed": "fix", "dropped": "drop", "chased": "chase", "measured": "measure",
                 "answered": "answer", "remembered": "remember", "covered": "cover", "noticed": "notice",
                 "described": "describe", "ignored": "ignore", "shared": "share"}
    if verb_past in irregular:
        return irregular[verb_past]
    return verb_past[:-3] + "y" if verb_past.endswith("ied") else verb_past[:-2]


def sentence(rng: random.Random) -> str:
    """One grammatical sentence."""
    w = _words()
    pick = {k: rng.choice(v) for k, v in w.items()}
    pick["name2"] = rng.choice([n for n in w["name"] if n != pick["name"]])
    pick["verb_base"] = _base(rng.choice(w["verb_past"]))
    text = rng.choice(TEMPLATES).format(**pick)
    return text[0].upper() + text[1:]


def script(subset: str, take_index: int, seed: int | str, n_sentences: int) -> list[str]:
    """The sentences of one take; each subset reads a different script."""
    rng = random.Random(f"{seed}:{subset}:{take_index}")
    return [sentence(rng) for _ in range(n_sentences)]
