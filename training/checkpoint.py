"""Checkpoints: written atomically (temp + rename), read with torch.load(weights_only=True) only."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

FORMAT = "a2f-checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """An unreadable or foreign checkpoint; the message names the file."""

    user_facing = True


def save(path: Path, state: dict[str, Any]) -> None:
    """Write a checkpoint so that a reader sees the old or the new file, never half of one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save({"format": FORMAT, "version": VERSION, **state}, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load(path: Path) -> dict[str, Any]:
    """Read a checkpoint without unpickling arbitrary objects."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no such checkpoint") from None
    except Exception as exc:  # noqa: BLE001 - torch raises many types for foreign or damaged files
        raise CheckpointError(f"{path}: not a readable a2f checkpoint ({type(exc).__name__}: {str(exc).splitlines()[0][:120]})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an a2f checkpoint")
    if state.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {state.get('version')} (expected {VERSION})")
    return state
