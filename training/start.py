"""Where a network starts: the pretrain stage's checkpoint of its kind and size (training/pretrain.py makes them)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

START_FIELDS = ("window", "window_future", "attention_std")  # settings a start's attention prior was made for


def checkpoint_for(pretrained: Path | None, kind: str, hidden: int | None) -> Path | None:
    """The pretrained checkpoint a network of `kind` and `hidden` starts from, if the pretrain stage made one."""
    if pretrained is None or hidden is None:
        return None
    path = pretrained / f"{kind}_{hidden}" / "best.pt"
    return path if path.is_file() else None


def provenance(start: Path) -> dict[str, str]:
    """What a model records of the checkpoint it started from: the network's name and the file's sha256."""
    return {"model": start.parent.name, "sha256": hashlib.sha256(start.read_bytes()).hexdigest()}


def start_weights(saved: dict, config: dict) -> dict[str, torch.Tensor]:
    """The weights a network of `config` (a TrainConfig's fields) takes from the pretrained checkpoint `saved`: its
    model, without the attention prior (`position`) unless it was made for the same window and focus, so that a
    searched or set `attention_std` still holds."""
    weights = dict(saved["model"])
    made_for = saved.get("config") or {}
    if any(made_for.get(k) != config.get(k) for k in START_FIELDS):
        weights.pop("position", None)
    return weights


def missing_stage(params: dict, pretrained: Path | None) -> str | None:
    """The line to log when the profile asks for pretrained starts that this workspace's pipeline cannot give (a
    pipelines.yaml written before the pretrain stage existed), else None."""
    from .items import profile

    asked = (profile(params).get("pretrain") or {}) if isinstance(params.get("train"), dict) else {}
    if pretrained is not None or not isinstance(asked, dict) or not asked.get("models"):
        return None
    return ("the profile's pretrain.models is set, but this workspace's pipelines.yaml has no pretrain stage: networks "
            "start fresh (add the stage from a2f's dag/templates/pipelines.yaml)")
