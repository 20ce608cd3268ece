"""Which models the `train` stage fits: ACTOR/MODEL items, by default every actor found in the workspace's takes."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from capture.records import read_json

_MODEL = re.compile(r"^(?P<model>mean_pose|hmm|ridge|lstm|bilstm_attn|facegood)(?:_(?P<hidden>\d+))?$")
_ACTOR = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
DEFAULT_HIDDEN = {"facegood": 150}  # sizes of kinds whose item name may omit it (FACEGOOD's dense layer)
MODELS_HELP = "mean_pose, hmm, ridge, lstm_H, bilstm_attn_H, facegood (or facegood_H: its dense width)"


def parse_item(item: str) -> tuple[str, str, int | None]:
    """Actor, model kind and hidden size of an item like 'F/bilstm_attn_256' (None where the name gives none)."""
    actor, _, model = (item or "").partition("/")
    m = _MODEL.match(model)
    if not _ACTOR.match(actor) or not m:
        raise ValueError(f"params.yaml: train.models: '{item}' is not ACTOR/MODEL (MODEL: {MODELS_HELP})")
    hidden = int(m.group("hidden")) if m.group("hidden") else None
    if m.group("model") in ("lstm", "bilstm_attn") and hidden is None:
        raise ValueError(f"params.yaml: train.models: '{item}' needs a hidden size, e.g. {item}_256")
    return actor, m.group("model"), hidden


def profile(params: dict[str, Any], actor: str | None = None) -> dict[str, Any]:
    """The active training profile's settings, with the actor's overrides (train.actors.ACTOR) on top."""
    cfg = params.get("train")
    if not isinstance(cfg, dict):
        raise ValueError("params.yaml: train: expected a mapping (profile, profiles, models, actors)")
    name = cfg.get("profile")
    profiles = cfg.get("profiles") or {}
    if not isinstance(profiles, dict):
        raise ValueError("params.yaml: train.profiles: expected a mapping of profile names to settings")
    if not isinstance(name, str) or name not in profiles:
        raise ValueError(f"params.yaml: train.profile: {name!r} is not one of {', '.join(map(str, profiles))}")
    if not isinstance(profiles[name], dict):
        raise ValueError(f"params.yaml: train.profiles.{name}: expected a mapping of settings")
    settings = dict(profiles[name])
    actors_cfg = cfg.get("actors") or {}
    if not isinstance(actors_cfg, dict):
        raise ValueError("params.yaml: train.actors: expected a mapping of actor names to settings")
    extra = (actors_cfg.get(actor) or {}) if actor else {}
    if not isinstance(extra, dict):
        raise ValueError(f"params.yaml: train.actors.{actor}: expected a mapping of settings")
    return {**settings, **extra}


def actors(root: Path) -> list[str]:
    """Actors of the workspace's takes (raw/*/*/session.json) that have a take not pinned to validation or test."""
    found: dict[str, bool] = {}
    for path in sorted((root / "raw").glob("*/*/session.json")):
        if any(p.startswith(".") for p in path.relative_to(root).parts):
            continue
        try:
            doc = read_json(path)  # bounded: a session.json of hundreds of MB is skipped, never read whole
            actor, split = str(doc["actor_id"]), doc.get("split")
        except (OSError, ValueError, KeyError, TypeError):
            continue  # the import stage reports unreadable records
        found[actor] = found.get(actor, False) or split in (None, "train")
    return sorted(a for a, trainable in found.items() if trainable)


def train_items(params: dict[str, Any], root: Path) -> list[str]:
    """Items of the train stage: `train.models` entries (ACTOR/MODEL, or MODEL for every actor), else every actor x the profile's models."""
    settings = profile(params)
    listed = params["train"].get("models") or settings.get("models") or []
    if not isinstance(listed, list):
        raise ValueError("params.yaml: train.models: expected a list of ACTOR/MODEL or MODEL entries")
    found = actors(root)
    out: list[str] = []
    for entry in listed:
        names = [str(entry)] if "/" in str(entry) else [f"{a}/{entry}" for a in found]
        for name in names:
            parse_item(name)
            if name not in out:
                out.append(name)
    return out


def take_cache(workspace: Path) -> Path:
    """Where a workspace keeps its takes uncompressed for memory-mapping (a cache: deleting it costs one reload)."""
    return workspace / ".a2f" / "cache" / "takes"
