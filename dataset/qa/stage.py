"""The `qa` stage: every aligned take judged against params.yaml's `qa:` gates, into qa/verdicts.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dag import durable

from dataset.qa import gates as qa
VERDICTS = "verdicts.json"
REPORT = "align_report.json"


def align_reports(aligned: Path) -> dict[str, dict]:
    """Each take's align report, by take id SUBSET/TAKE (hidden and temporary folders skipped)."""
    out: dict[str, dict] = {}
    for f in sorted(aligned.glob(f"*/*/{REPORT}")):
        rel = f.relative_to(aligned)
        if any(part.startswith(".") for part in rel.parts):
            continue
        try:
            out[f"{rel.parts[0]}/{rel.parts[1]}"] = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise qa.QAError(f"{f}: unreadable align report ({exc}); rerun align") from None
    return out


def judge_all(reports: dict[str, dict], gates: qa.Gates) -> dict[str, Any]:
    """The verdicts record: gates used, one verdict per take, and the summary."""
    verdicts = [qa.verdict(take, reports[take], gates) for take in sorted(reports)]
    unknown = sorted(set(gates.accept) - set(reports))
    return {"schema_version": qa.VERSION, "gates": {n: getattr(gates, n) for n in gates.names()},
            "takes": {v["take"]: v for v in verdicts}, "summary": qa.summary(verdicts), "accepted_unknown": unknown}


def read_verdicts(folder: Path) -> dict[str, Any]:
    """qa/verdicts.json, checked for its schema version; QAError naming the file otherwise."""
    path = folder / VERDICTS
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise qa.QAError(f"{path}: unreadable QA verdicts ({exc}); rerun qa") from None
    if not isinstance(doc, dict) or doc.get("schema_version") != qa.VERSION:
        raise qa.QAError(f"{path}: QA verdicts of another version; rerun qa")
    return doc


def run(params: dict, ctx) -> None:
    """Pipeline stage: judge every aligned take; held-back takes are logged with their reasons."""
    gates = qa.Gates.from_params(params.get("qa"))
    doc = judge_all(align_reports(ctx.deps[0]), gates)
    durable.write_text(ctx.outs[0] / VERDICTS, json.dumps(doc, indent=2) + "\n")
    for take, v in doc["takes"].items():
        for f in v["failed"]:
            how = "accepted" if f["accepted"] else "held back"
            ctx.log.warning("qa %s: %s: %s (%s)", take, how, f["reason"], f["gate"])
    for take in doc["accepted_unknown"]:
        ctx.log.warning("qa.accept names %s, which has no aligned take", take)
    s = doc["summary"]
    ctx.log.info("qa: %d of %d takes pass; held back: %s", s["passed"], s["takes"], ", ".join(s["held_back"]) or "none")
