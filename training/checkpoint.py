"""Checkpoints: written durably (dag.durable), read with torch.load(weights_only=True) only."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import torch

from dag import durable
from dag.errors import InputError

FORMAT = "a2f-checkpoint"
VERSION = 1


class CheckpointError(InputError):
    """An unreadable or foreign checkpoint; the message names the file."""


def canonical(obj: Any) -> Any:
    """A copy whose pickle depends only on values: equal strings are one object and every tensor has its own
    storage, so a resumed run (objects read back from a checkpoint) writes the bytes an uninterrupted one does."""
    if isinstance(obj, dict):
        return {canonical(k): canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(canonical(v) for v in obj)
    if isinstance(obj, str):
        return sys.intern(str(obj))
    if isinstance(obj, torch.Tensor):
        return obj.detach().clone().contiguous()
    return obj


def save(path: Path, state: dict[str, Any]) -> None:
    """Write a checkpoint so that a reader sees the old or the new file, never half of one; the same state gives
    the same bytes."""
    record = canonical({"format": FORMAT, "version": VERSION, **state})
    with durable.replacing(path) as tmp, open(tmp, "wb") as fh:  # a file object: the archive's inner name is fixed,
        torch.save(record, fh)  # not the temp file's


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
