"""The concurrency campaign: rounds of N real `a2f` commands started at the same moment on one small workspace
(add-take of new and existing subsets, two add-takes of one name, qa accept and revoke, attach-solver --replace,
`a2f run import`), then a check that every record is whole (catalog.yaml, params.yaml, each take's session.json,
no temporary folder left) and that every command's effect is present or it was refused in one line (exit code and
one `a2f: error:` line: "busy" after the records lock's bounded wait, "exists" for the second take of one name).
After the rounds one `a2f run import` reads every take back. See tests/concurrent_records.py.

    python bench/concurrency.py --rounds 100             # N = 2, 4, 8; writes bench/results/concurrency.json

`a2f push` is not in the mix: it needs shards (a whole pipeline per round) and an S3 server; it holds the run
mutex (tests/dag/test_mutex.py checks that it is refused while a run holds the workspace, and the reverse).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.concurrent_records import KINDS, Workspace  # noqa: E402

FRESH_EVERY = 25  # rounds on one workspace before a fresh one (keeps each round cheap)


def campaign(n: int, rounds: int, say=print) -> dict:
    """`rounds` rounds of `n` commands; the totals and every finding."""
    totals: Counter = Counter()
    refused: Counter = Counter()
    lost: list[str] = []
    broken: list[str] = []
    final_fail: list[str] = []
    started = time.monotonic()
    done = 0
    while done < rounds:
        with tempfile.TemporaryDirectory(prefix=f"a2f-conc{n}-") as tmp:
            w = Workspace(Path(tmp))
            for r in range(done, min(rounds, done + FRESH_EVERY)):
                res = w.round(n, r)
                totals.update(commands=res.commands, succeeded=res.succeeded)
                refused.update(res.refused)
                lost += [f"round {r}: {x}" for x in res.lost]
                broken += [f"round {r}: {x}" for x in res.broken]
                done += 1
            final = w.final_import()
            if final.returncode != 0:
                final_fail.append(final.stderr.strip()[-300:])
        say(f"N={n}: {done}/{rounds} rounds, {len(lost)} lost, {len(broken)} broken ({time.monotonic() - started:.0f} s)")
    return {"n": n, "rounds": rounds, "commands": totals["commands"], "succeeded": totals["succeeded"],
            "refused": dict(refused), "lost_writes": len(lost), "broken_records": len(broken),
            "final_import_failures": len(final_fail), "seconds": round(time.monotonic() - started, 1),
            "findings": (lost + broken + final_fail)[:50]}


def main() -> int:
    """Run the campaign and write its results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=100, help="rounds per N")
    ap.add_argument("--n", default="2,4,8", help="commands started at once, comma-separated")
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "concurrency.json"))
    args = ap.parse_args()
    runs = [campaign(int(n), args.rounds) for n in args.n.split(",")]
    summary = {"rounds": sum(r["rounds"] for r in runs), "commands": sum(r["commands"] for r in runs),
               "lost_writes": sum(r["lost_writes"] for r in runs), "broken_records": sum(r["broken_records"] for r in runs),
               "final_import_failures": sum(r["final_import_failures"] for r in runs),
               "refused": dict(sum((Counter(r["refused"]) for r in runs), Counter())),
               "mix": list(KINDS), "push": "not in the mix (needs shards and an S3 server)",
               "command": f"python bench/concurrency.py --rounds {args.rounds} --n {args.n}",
               "machine": f"{platform.machine()}, {platform.python_version()}"}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"summary": summary, "runs": runs}, indent=1) + "\n")
    print(json.dumps(summary))
    bad = summary["lost_writes"] + summary["broken_records"] + summary["final_import_failures"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
