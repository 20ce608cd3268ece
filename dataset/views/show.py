"""`a2f show TAKE`: everything the workspace's records say about one take, paths relative to the workspace."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import yaml

from dataset.qa.gates import QAError
from dataset.qa.stage import VERDICTS
from dataset.views.takes import _json


def _models(root: Path, take: str) -> list[dict[str, Any]]:
    out = []
    for summary in sorted(root.glob("models/*/*/summary.json")):
        doc = _json(summary) or {}
        roles = [role for role, key in (("trained on", "fitted_on"), ("early-stopped on", "validation_takes"))
                 if take in (doc.get(key) or [])]
        if roles:
            out.append({"model": str(summary.parent.relative_to(root)), "as": " and ".join(roles)})
    return out


def _tune(root: Path, take: str, actor: Any) -> dict[str, Any] | None:
    """What the tune stage chose for the take's actor, and which fold held the take out."""
    if not isinstance(actor, str) or not actor or "/" in actor or actor.startswith("."):
        return None
    rel = f"tuned/{actor}/best.json"
    doc = _json(root / rel)
    if not isinstance(doc, dict):
        return None
    folds = doc.get("folds") or []
    held = [i + 1 for i, fold in enumerate(folds) if isinstance(fold, list) and take in fold]
    cv = doc.get("cv") if isinstance(doc.get("cv"), dict) else {}
    motion = cv.get("motion") if isinstance(cv.get("motion"), dict) else {}
    return {"file": rel, "settings": doc.get("settings") or {}, "cv_gain_below_mean_pose": cv.get("gain_mean"),
            "cv_r": motion.get("r"), "cv_std_ratio": motion.get("std_ratio"),
            "held_out_in_fold": held[0] if held else None, "trials": doc.get("trials")}


def _shard(root: Path, take: str) -> dict[str, Any] | None:
    manifest = _json(root / "shards" / "_manifest.json") or {}
    for rel, entry in (manifest.get("files") or {}).items():
        if isinstance(entry, dict) and entry.get("take") == take:
            return {"file": f"shards/{rel}", **{k: entry[k] for k in ("split", "rows", "bytes", "sha256") if k in entry}}
    return None


def record(root: Path, take: str) -> dict[str, Any]:
    """The take's records: session, import and align reports, QA verdict, shard file, models, stage states."""
    from dag import spec
    from dag.itemstate import States, per_item_stages

    take = take.strip("/")
    pipeline = spec.load(root)
    states = States(root, pipeline)
    stages = {n: states.stage(n, {take}).get(take) for n in per_item_stages(pipeline)}
    if not (root / "raw" / take).is_dir() and not any(stages.values()):
        raise QAError(f"{take}: no such take (expected SUBSET/TAKE, e.g. from `a2f takes`)")
    files = {"session": f"raw/{take}/session.json", "import": f"imported/{take}/import_report.json",
             "align": f"aligned/{take}/align_report.json"}
    doc: dict[str, Any] = {"take": take}
    for key, rel in files.items():
        body = _json(root / rel)
        doc[key] = {"file": rel, **body} if body is not None else None
    doc["qa"] = ((_json(root / "qa" / VERDICTS) or {}).get("takes") or {}).get(take)
    doc["shard"] = _shard(root, take) or ({"held_back": True} if doc["qa"] and not doc["qa"]["passed"] else None)
    doc["models"] = _models(root, take)
    doc["tune"] = _tune(root, take, (doc["session"] or {}).get("actor_id"))
    doc["stages"] = {n: (None if s is None else {"state": s.state, **({"why": s.why} if s.why else {})}) for n, s in stages.items()}
    return doc


def cmd_show(args: argparse.Namespace) -> int:
    """Print one take's records (YAML, or JSON with --format json)."""
    doc = record(Path(args.C).resolve(), args.take)
    print(json.dumps(doc, indent=2) if args.format == "json" else yaml.safe_dump(doc, sort_keys=False, width=120).rstrip())
    return 0
