"""Hostile names (tests/hostile.py): every name with '/', '..', '$', '|', ',', quotes, markup, control and bidi
characters at every place a2f takes a name, refused in one line or carried intact through CSV, JSON, Markdown, HTML,
plots and logs. Writes bench/results/hostile_names.json: cases, refused, carried intact, broken (the goal: 0).

    python bench/hostile_names.py            # about 3 minutes on 2 shared cores
    python bench/hostile_names.py --quick    # the tests' names only
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from dataclasses import asdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests import hostile as H  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only the names the tests use")
    ap.add_argument("--out", help="results file (default bench/results/hostile_names.json; --quick: none)")
    args = ap.parse_args()
    names = {k: H.HOSTILE[k] for k in H.KEEP} if args.quick else H.HOSTILE
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="a2f-hostile-") as tmp:
        outcomes = H.campaign(Path(tmp), names)
    tally = Counter(o.result for o in outcomes)
    by_place: dict[str, Counter] = {}
    for o in outcomes:
        by_place.setdefault(o.place, Counter())[o.result] += 1
    summary = {"names": len(names), "cases": len(outcomes), "refused": tally["refused"], "carried_intact": tally["carried"],
               "broken": tally["broken"], "wall_s": round(time.monotonic() - t0, 1)}
    doc = {"summary": summary, "by_place": {p: dict(c) for p, c in by_place.items()},
           "names": {k: repr(v) for k, v in names.items()}, "outcomes": [asdict(o) for o in outcomes]}
    for place, c in by_place.items():
        print(f"{place:<40} refused {c['refused']:>3}  carried {c['carried']:>3}  broken {c['broken']:>3}", file=sys.stderr)
    for o in outcomes:
        if o.result == "broken":
            print(f"BROKEN {o.place} [{o.case}]: {o.detail}", file=sys.stderr)
    print(json.dumps(summary))
    out = args.out or (None if args.quick else REPO / "bench" / "results" / "hostile_names.json")
    if out:
        Path(out).write_text(json.dumps(doc, indent=1, ensure_ascii=True) + "\n", encoding="utf-8")
    return 1 if tally["broken"] else 0


if __name__ == "__main__":
    sys.exit(main())
