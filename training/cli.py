"""`a2f train`: train one network directly on a workspace's shards (resumable; DDP under torchrun)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def cmd_train(args: argparse.Namespace) -> int:
    """Train --model with --hidden on --subsets' train takes, early-stopped on their validation takes."""
    from dag import durable
    from dag.errors import UserError
    from dag.params import load_yaml
    from dataset.shards.loader import RigMismatch, is_remote, load_takes, read_manifest

    from .checkpoint import CheckpointError
    from .stage import profile, take_cache
    from .inputs import inputs
    from .trainer import config, train

    root = Path(args.C).resolve()
    shards = (args.shards if is_remote(args.shards) else Path(args.shards)) if args.shards else root / "shards"
    if not is_remote(shards) and not (shards / "_manifest.json").is_file():
        raise UserError(f"{shards}: no shard dataset (run `a2f run shard` first, or give --shards)", code=2)
    subsets = [s.strip() for s in args.subsets.split(",") if s.strip()]
    settings = {}
    if (root / "params.yaml").is_file():
        try:
            settings = profile({"train": {**(load_yaml(root / "params.yaml").get("train") or {}),
                                          **({"profile": args.profile} if args.profile else {})}})
            settings.pop("models", None)
        except (ValueError, KeyError) as exc:
            raise UserError(str(exc), code=2) from None
    cfg = config(args.model, args.hidden, settings)  # a kind with a window of its own (facegood) keeps it
    for key in ("epochs", "lr", "threads", "seed"):
        if getattr(args, key) is not None:
            setattr(cfg, key, getattr(args, key))
    if args.max_runs is not None:
        cfg.max_runs_per_epoch = args.max_runs
    try:
        manifest = read_manifest(shards)
        train_takes = load_takes(shards, subsets, "train", take_cache(root))
        val_takes = load_takes(shards, subsets, "validation", take_cache(root))
        train_takes, val_takes = inputs(train_takes, args.model, str(shards)), inputs(val_takes, args.model, str(shards))
    except (RigMismatch, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    if not train_takes:
        raise UserError(f"{shards}: no training takes in {', '.join(subsets)}", code=2)
    recs = [manifest["subsets"][s] for s in subsets if s in manifest["subsets"]]
    actors = sorted({r["actor"] for r in recs})
    actor = actors[0] if len(actors) == 1 else "mixed"
    meta = {"rig": manifest["rigs"][recs[0]["rig"]], "features": manifest["features"]}
    out = Path(args.out) if args.out else root / "models" / actor / f"{args.model}_{args.hidden}"
    out.mkdir(parents=True, exist_ok=True)

    def progress(e: dict) -> None:
        if e["step"] == 1 or e["step"] % 50 == 0:
            print(f"train {args.model}_{args.hidden} epoch {e['epoch']}/{e['epochs']} step {e['step']}/{e['steps']} "
                  f"loss {e['loss']:.5f} {e['windows_per_s']:.0f} windows/s ETA {e['eta_s']:.0f}s", flush=True)

    try:
        summary = train(cfg, train_takes, val_takes, out, progress=progress, log=lambda s: print(s, flush=True), meta=meta)
    except CheckpointError as exc:
        raise UserError(str(exc), code=2) from None
    if summary.get("rank", 0) == 0:  # under torchrun only rank 0 writes, as it alone writes checkpoints
        durable.write_text(out / "summary.json", json.dumps({"model": args.model, "hidden": args.hidden, **summary}, indent=2) + "\n")
    print(json.dumps(summary), flush=True)
    return 0
