"""Cross-validated estimates from the tune stage (tuned/<actor>/best.json), for the reports beside each test figure."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from dag.yamlio import read_bounded

MAX_BEST = 1 << 20  # a best.json is a few kB
MAX_TRIALS = 4 << 20  # a trials.csv: one short line per trial


def _summary(cv: dict | None) -> dict | None:
    if not cv:
        return None
    motion = cv.get("motion") if isinstance(cv.get("motion"), dict) else {}  # absent before out-of-fold motion
    return ({k: cv[k] for k in ("gain_mean", "ratio_std", "gain_min", "gain_max")} | {"folds": len(cv["folds"])}
            | {f"cv_{k}": _figure(motion.get(k)) for k in ("r", "std_ratio")})


def _figure(value) -> float | None:
    """A finite number from a record, else None (the reports print None as a dash)."""
    import math

    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    return float(value) if ok else None


def read_estimates(tuned: Path) -> dict[str, dict]:
    """Per actor: the chosen settings' cross-validated gain below the mean pose (mean, spread, range over folds),
    the profile defaults' (trial 0), the takes and minutes it rests on, and its warnings."""
    out: dict[str, dict] = {}
    if not tuned.is_dir():
        return out
    for path in sorted(tuned.glob("*/best.json")):
        doc = json.loads(read_bounded(path, str(path), MAX_BEST))
        out[str(doc["actor"])] = {"model": doc["model"], "searched": doc["searched"], "trials": doc["trials"],
                                  "pruned": doc["pruned"], "settings": doc["settings"], "cv": _summary(doc.get("cv")),
                                  "default_cv": _summary(doc.get("default_cv")), "takes": doc["takes"],
                                  "minutes": doc["minutes"], "warnings": list(doc.get("warnings") or []),
                                  "fixed_by_actor": doc.get("fixed_by_actor") or {}, "pretrained": _start(doc),
                                  "trial_rows": _trials(path.parent / "trials.csv")}
    return out


def _start(doc: dict) -> str | None:
    """The pretrained network the search's folds started from (best.json's `pretrained`), else None."""
    start = doc.get("pretrained")
    name = start.get("model") if isinstance(start, dict) else None
    return name if isinstance(name, str) else None


def _trials(path: Path) -> list[dict[str, str]]:
    """The trials table's rows (text cells, as the CSV has them); none when there is no table."""
    if not path.is_file():
        return []
    return list(csv.DictReader(io.StringIO(read_bounded(path, str(path), MAX_TRIALS).decode("utf-8"))))
