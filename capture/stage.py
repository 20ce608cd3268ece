"""Capture stages: `fixtures` (the synthetic performer records a take) and `capture` (a fixture replayed
through the depthai capture pipeline into a raw session folder); one item per take (`F1/sim-000`)."""

from __future__ import annotations

import re
from typing import Any

from .sim.export import write_take
from .sim.faults import FaultConfig
from .sim.performer import perform

_ITEM = re.compile(r"^(F[1-4]|M[12])/sim-(\d{3,})$")


def parse_item(item: str) -> tuple[str, int]:
    """Subset and take index of an item like 'F1/sim-000'."""
    m = _ITEM.match(item or "")
    if not m:
        raise ValueError(f"params.yaml: capture.takes: '{item}' is not SUBSET/sim-NNN (e.g. F1/sim-000)")
    return m.group(1), int(m.group(2))


def simulate(params: dict[str, Any], ctx) -> None:
    """Perform and record the take named by the item into the stage's temporary out folder."""
    cfg = params["capture"]
    subset, index = parse_item(ctx.item)
    faults = FaultConfig.from_params(cfg.get("faults"))
    video = cfg.get("video", "rgbd")
    if video not in ("rgbd", "none"):
        raise ValueError(f"params.yaml: capture.video: {video!r} is not 'rgbd' or 'none'")
    ctx.progress(0, 2, "steps", force=True)
    take = perform(subset, index, float(cfg["take_seconds"]), int(cfg["seed"]), faults)
    ctx.progress(1, 2, "steps", force=True)
    session = write_take(take, ctx.outs[0], video=video == "rgbd")
    ctx.log.info("take %s/%s: %d frames (%d dropped), %.1f s audio", subset, session.take_id, session.counts.frames,
                 session.counts.dropped_frames, len(take.audio) / session.audio.sample_rate)
    ctx.progress(2, 2, "steps", force=True)


def take_list(minutes: dict[str, float], take_seconds: float) -> list[str]:
    """Item names for `minutes` of session per subset in takes of about `take_seconds`."""
    out = []
    for subset, mins in minutes.items():
        n = max(1, round(mins * 60 / take_seconds))
        out += [f"{subset}/sim-{i:03d}" for i in range(n)]
    return out


def replay(params: dict[str, Any], ctx) -> None:
    """Replay the item's fixture through the capture pipeline into the raw session folder."""
    from .replay import replay_take

    import os

    ref = os.path.relpath(ctx.deps[0], ctx.root).replace(os.sep, "/")  # records name paths relative to the workspace
    session = replay_take(ctx.deps[0], ctx.outs[0], fixture_ref=ref)
    ctx.log.info("replayed %s: %d frames, %d dropped", ref, session.counts.frames, session.counts.dropped_frames)
