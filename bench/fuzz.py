"""Fuzz every reader of user input with Hypothesis (tests/fuzz.py): exports (Faceshift CSV, Live Link CSV,
.npy/.npz matrices), session.json, pipelines.yaml, params.yaml, dvc.yaml, WAV headers and YAML bombs. Counts
inputs, results, one-line refusals and anything else (a traceback: a failure), the slowest input (a hang shows
here) and the process's peak RSS after each reader, under an address-space limit (--memory-mb: a bomb that got
through ends in MemoryError, counted as a traceback).

    python bench/fuzz.py --inputs 10000            # about 10 minutes on 2 cores; writes bench/results/fuzz.json
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests import fuzz as F  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=10000, help="generated inputs per reader")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--readers", default=",".join(F.READERS))
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "fuzz.json"))
    ap.add_argument("--memory-mb", type=int, default=4096, help="address-space limit of this process (RLIMIT_AS)")
    args = ap.parse_args()
    limit = args.memory_mb << 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    rows = {}
    for name in args.readers.split(","):
        t0 = time.monotonic()
        with tempfile.TemporaryDirectory(prefix="a2f-fuzz-") as tmp:
            tally = F.fuzz(name, args.inputs, Path(tmp), seed=args.seed)
        rows[name] = {"inputs": tally.inputs, "results": tally.accepted, "one_line_errors": tally.refused,
                      "tracebacks": len(tally.failures), "slowest_input_s": round(tally.slowest_s, 3),
                      "wall_s": round(time.monotonic() - t0, 1), "first_failure": tally.failures[:1],
                      "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)}
        print(f"{name:<16} {tally.inputs:>6} inputs: {tally.accepted:>5} results, {tally.refused:>5} one-line errors, "
              f"{len(tally.failures)} tracebacks; slowest {tally.slowest_s:.3f} s ({rows[name]['wall_s']} s), "
              f"peak RSS {rows[name]['peak_rss_mb']} MB", file=sys.stderr)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0 if all(r["tracebacks"] == 0 for r in rows.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
