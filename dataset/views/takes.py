"""`a2f takes`: one row per take from the records alone (session, align report, QA verdict, manifest, lock)."""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path
from typing import Any

from dataset.qa.stage import VERDICTS

COLUMNS = ["take", "subset", "actor", "rig", "split", "duration_s", "frames", "dropped", "masked_pct",
           "offset_ms", "offset_z", "drift_ppm", "qa"]


def _json(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _splits(root: Path) -> dict[str, str]:
    manifest = _json(root / "shards" / "_manifest.json") or {}
    return {f.get("take"): f.get("split") for f in (manifest.get("files") or {}).values() if isinstance(f, dict)}


def _qa_text(v: dict | None) -> str:
    if v is None:
        return "not judged"
    held = [f["gate"] for f in v["failed"] if not f["accepted"]]
    if held:
        return "held back: " + ", ".join(held)
    accepted = [f["gate"] for f in v["failed"] if f["accepted"]]
    return "pass (accepted: " + ", ".join(accepted) + ")" if accepted else "pass"


def _measures(row: dict, report: dict | None, session: dict | None) -> None:
    if report:
        row.update(duration_s=round(report["frames"] / 30.0, 2), frames=report["frames"],
                   dropped=report.get("dropped_camera_frames"),
                   masked_pct=round(100.0 * report["masked_frames"] / max(report["frames"], 1), 1))
        if report.get("mouth_channels"):
            row.update(offset_ms=round(1000 * report["residual_s"], 1), offset_z=report["confidence_z"])
        clocked = report.get("audio_clock") or report.get("session_source") not in ("capture", "replay", "simulate")
        row["drift_ppm"] = report.get("audio_drift_ppm") if clocked else None
    elif session:
        counts = session.get("counts") or {}
        start, end = session.get("capture_start"), session.get("capture_end")
        if isinstance(start, (int, float)) and isinstance(end, (int, float)):
            row["duration_s"] = round(end - start, 2)
        row.update(frames=counts.get("frames"), dropped=counts.get("dropped_frames"))


def take_ids(root: Path, stage_keys: list[set[str]]) -> list[str]:
    """Every take the workspace knows: raw session folders and per-take items of the pipeline."""
    found = {f"{p.parent.parent.name}/{p.parent.name}" for p in root.glob("raw/*/*/session.json")
             if not any(part.startswith(".") for part in p.relative_to(root).parts)}
    for keys in stage_keys:
        found |= {k for k in keys if k.count("/") == 1}
    return sorted(found)


def rows(root: Path, subset: str | None = None) -> tuple[list[dict[str, Any]], list[str]]:
    """The table's rows and the per-take stage names whose state each row carries."""
    from dag import spec
    from dag.itemstate import States, per_item_stages

    pipeline = spec.load(root)
    states = States(root, pipeline)
    stages = per_item_stages(pipeline)
    by_stage = {name: states.stage(name) for name in stages}
    verdicts = (_json(root / "qa" / VERDICTS) or {}).get("takes") or {}
    splits = _splits(root)
    out = []
    for take in take_ids(root, [set(v) for v in by_stage.values()]):
        sub = take.split("/", 1)[0]
        if subset and sub != subset:
            continue
        session = _json(root / "raw" / take / "session.json")
        report = _json(root / "aligned" / take / "align_report.json")
        row: dict[str, Any] = {c: None for c in COLUMNS}
        row.update(take=take, subset=sub, actor=(session or {}).get("actor_id"), rig=(session or {}).get("rig"),
                   split=splits.get(take) or ((session or {}).get("split") and f"{session['split']} (pinned)") or "")
        _measures(row, report, session)
        row["qa"] = _qa_text(verdicts.get(take))
        row["qa_reasons"] = [f["reason"] for f in (verdicts.get(take) or {}).get("failed", []) if not f["accepted"]]
        for name in stages:
            st = by_stage[name].get(take)
            row[name] = "-" if st is None else (f"{st.state}: {st.why}" if st.why else st.state)
        out.append(row)
    return out, stages


def _table(data: list[dict], cols: list[str]) -> str:
    def cell(v: Any) -> str:
        return "" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))

    grid = [cols] + [[cell(r[c]) for c in cols] for r in data]
    widths = [max(len(row[i]) for row in grid) for i in range(len(cols))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip() for row in grid)


def cmd_takes(args: argparse.Namespace) -> int:
    """Print one row per take (table, json or csv)."""
    root = Path(args.C).resolve()
    data, stages = rows(root, args.subset)
    if args.held_back:
        data = [r for r in data if r["qa"].startswith("held back")]
    cols = COLUMNS + stages
    if args.format == "json":
        print(json.dumps(data, indent=2))
    elif args.format == "csv":
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=cols + ["qa_reasons"], lineterminator="\n")
        writer.writeheader()
        writer.writerows({**r, "qa_reasons": "; ".join(r["qa_reasons"])} for r in data)
        sys.stdout.write(buf.getvalue())
    else:
        print(_table(data, cols) if data else "no takes")
        held = [r for r in data if r["qa"].startswith("held back")]
        for r in held:
            print(f"{r['take']}: held back: {'; '.join(r['qa_reasons'])}")
        print(f"{len(data)} take(s), {len(held)} held back by QA")
    return 0
