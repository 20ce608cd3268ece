"""`a2f metrics show|diff`: held-out RMSE per model and set from reports/rmse.json, and its change between the
workspace and another run folder or a git revision, in the manner of `dvc metrics diff`."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from dag.errors import InputError

REPORT = "reports/rmse.json"
TABLES = (("simulated", "models"), ("real", "real"))
MOTION_STATS = ("r", "std_ratio", "p99_ratio")  # motion_summary's medians (training.motion.STATS)


class MetricsError(InputError):
    """A metrics source that cannot be read; the message names it."""


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def flatten(report: dict) -> dict[tuple[str, str, str], float]:
    """{(table, model, set): value} from an rmse.json: RMSE of its `models` and `real` tables (full model names),
    the medians of its motion_summary (("motion", model, "SET stat")) and the counts of its QA summary."""
    out: dict[tuple[str, str, str], float] = {}
    for table, key in TABLES:
        for model, sets in (report.get(key) or {}).items():
            for name, value in (sets or {}).items():
                if _number(value):
                    out[(table, str(model), str(name))] = float(value)
    for model, sets in (report.get("motion_summary") or {}).items():
        for name, medians in (sets or {}).items():
            for stat in MOTION_STATS:
                value = medians.get(stat) if isinstance(medians, dict) else None
                if _number(value):
                    out[("motion", str(model), f"{name} {stat}")] = float(value)
    for actor, est in (report.get("estimates") or {}).items():  # the tune stage's choice and its estimate per actor
        cv = (est or {}).get("cv") or {}
        for key, name in (("gain_mean", "cv gain"), ("cv_r", "cv r"), ("cv_std_ratio", "cv std_ratio")):
            if _number(cv.get(key)):
                out[("tune", str(actor), name)] = float(cv[key])
        for key, value in sorted(((est or {}).get("settings") or {}).items()):
            if _number(value):
                out[("tune", str(actor), str(key))] = float(value)
    qa = report.get("qa") or {}
    if qa:  # the QA summary: how many takes there were, passed, were held back (and by which gate)
        out[("qa", "-", "takes")] = int(qa.get("takes", 0))
        out[("qa", "-", "passed")] = int(qa.get("passed", 0))
        out[("qa", "-", "held back")] = len(qa.get("held_back") or [])
        for gate, n in (qa.get("held_back_by_gate") or {}).items():
            out[("qa", str(gate), "held back")] = int(n)
    return out


def load(source: str, root: Path) -> tuple[dict, str]:
    """An rmse.json from a run folder (its reports/rmse.json, or rmse.json in it) or a git revision of the workspace."""
    folder = Path(source)
    if not folder.is_absolute():
        folder = root / folder
    for path in (folder / REPORT, folder / "rmse.json", folder):
        if path.is_file():
            try:
                return json.loads(path.read_text(encoding="utf-8")), str(path)
            except (OSError, ValueError) as exc:
                raise MetricsError(f"{path}: not a readable rmse.json ({exc})") from None
    proc = subprocess.run(["git", "-C", str(root), "show", f"{source}:{REPORT}"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise MetricsError(f"{source}: neither a run folder with {REPORT} nor a git revision of the workspace that has it")
    try:
        return json.loads(proc.stdout), f"{source}:{REPORT}"
    except ValueError as exc:
        raise MetricsError(f"{source}:{REPORT}: not valid JSON ({exc})") from None


def diff(old: dict, new: dict) -> list[dict]:
    """Rows of (table, model, set, old, new, delta) for every key either side has, sorted."""
    a, b = flatten(old), flatten(new)
    rows = []
    for key in sorted(set(a) | set(b)):
        o, n = a.get(key), b.get(key)
        rows.append({"table": key[0], "model": key[1], "set": key[2], "old": o, "new": n,
                     "delta": None if o is None or n is None else round(n - o, 6)})
    return rows


def _fmt(v: float | None, sign: bool = False) -> str:
    if isinstance(v, int):  # a count (the QA summary)
        return f"{v:+d}" if sign else str(v)
    return "-" if v is None else (f"{v:+.4f}" if sign else f"{v:.4f}")


def render(rows: list[dict], fmt: str, columns: tuple[str, ...]) -> str:
    """Rows as an aligned table, markdown or JSON."""
    if fmt == "json":
        return json.dumps(rows, indent=1)
    head = list(columns)
    body = [[str(r[c]) if c in ("table", "model", "set") else _fmt(r[c], c == "delta") for c in columns] for r in rows]
    if fmt == "md":
        return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(b) + " |" for b in body])
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    return "\n".join("  ".join(x.ljust(w) for x, w in zip(line, widths)).rstrip() for line in [head, *body])


def cmd_metrics(args) -> int:
    """CLI entry of `a2f metrics`."""
    from dag.errors import UserError

    root = Path(args.C).resolve()
    try:
        new, _ = load((args.old if args.action == "show" else args.new) or str(root), root)
        if args.action == "show":
            rows = [{"table": t, "model": m, "set": s, "rmse": v} for (t, m, s), v in sorted(flatten(new).items())]
            print(render(rows, args.format, ("table", "model", "set", "rmse")))
            return 0
        if not args.old:
            raise UserError("a2f metrics diff OLD [NEW]: name the run folder or git revision to compare with", code=2)
        old, where = load(args.old, root)
    except MetricsError as exc:
        raise UserError(str(exc), code=2) from None
    rows = diff(old, new)
    if args.changed:
        rows = [r for r in rows if r["delta"] != 0]
    print(render(rows, args.format, ("table", "model", "set", "old", "new", "delta")))
    return 0
