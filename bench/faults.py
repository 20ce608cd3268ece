"""The fault campaign: SIGKILL a small but complete pipeline (three simulated takes plus one external take, -j 2,
fixtures to reports/) at random moments, rerun it, and compare every output and pipelines.lock byte for byte with
a clean run. Kills land at a random time, or at a named point (dag/faults.py): while hashing, as a worker starts an
item, in the middle of training, between an item's rename and its lock write, or just after a lock write.

    python bench/faults.py --trials 100            # about 25 minutes on 2 cores; writes bench/results/faults.json

Only the fields declared as timestamps in tests/campaign.py (TIMESTAMP_FIELDS) are blanked before comparing.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests import campaign as C  # noqa: E402

STAGES = ["fixtures", "capture", "import", "align", "features", "shard", "train", "evaluate"]


def draw_kill(rng: random.Random, clean_s: float) -> tuple[str, dict]:
    """A kill moment: a random delay, or a named point with a random count."""
    kind = rng.choices(["delay", "hash", "start", "progress", "commit", "locked"], [4, 1, 2, 1, 1, 1])[0]
    if kind == "delay":
        delay = round(rng.uniform(0.3, clean_s), 2)
        return f"delay {delay:.2f} s", {"delay_s": delay}
    if kind == "hash":
        n = rng.randint(1, 400)
        return f"hash:{n}", {"point": f"hash:{n}"}
    if kind == "start":
        stage = rng.choice(STAGES)
        n = rng.randint(1, 2)
        return f"start:{stage}:{n}", {"point": f"start:{stage}:{n}"}
    if kind == "progress":
        n = rng.randint(1, 2)
        return f"progress:train:{n}", {"point": f"progress:train:{n}"}
    n = rng.randint(1, 30)
    return f"{kind}:{n}", {"point": f"{kind}:{n}"}


def trial(template: Path, clean: dict[str, str], work: Path, label: str, how: dict) -> dict:
    """One kill, rerun and comparison."""
    ws = C.copy_workspace(template, work / "ws")
    t0 = time.monotonic()
    ended = C.kill_at(ws, **how)
    killed_after = time.monotonic() - t0
    unvouched = C.unvouched(ws)
    rerun = C.run(ws)
    outputs = C.outputs(ws)
    diff = C.differences(clean, outputs)
    again = C.run(ws)
    result = {"kill": label, "ended": ended, "killed_after_s": round(killed_after, 2), "unvouched": unvouched,
              "rerun_exit": rerun.returncode, "differences": diff, "files": len(outputs),
              "up_to_date_after": again.returncode == 0 and "Everything is up to date" in again.stderr + again.stdout}
    import shutil

    shutil.rmtree(work / "ws", ignore_errors=True)
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100, help="kill trials that actually killed a run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "faults.json"))
    args = ap.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="a2f-faults-") as tmp:
        work = Path(tmp)
        template = C.build(work / "template", C.make_external(work / "external"))
        ws = C.copy_workspace(template, work / "clean")
        t0 = time.monotonic()
        proc = C.run(ws)
        clean_s = time.monotonic() - t0
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return 1
        clean = C.outputs(ws)
        print(f"clean run: {len(clean)} output files in {clean_s:.1f} s", file=sys.stderr)
        results: list[dict] = []
        attempts = 0
        while sum(r["ended"].startswith("killed") for r in results) < args.trials and attempts < 3 * args.trials:
            attempts += 1
            label, how = draw_kill(rng, clean_s)
            r = trial(template, clean, work, label, how)
            results.append(r)
            bad = r["unvouched"] or r["differences"] or r["rerun_exit"] != 0 or not r["up_to_date_after"]
            killed = sum(x["ended"].startswith("killed") for x in results)
            print(f"[{killed}/{args.trials}] {label:<26} {r['ended']:<22} after {r['killed_after_s']:5.1f} s: "
                  f"{'FAIL ' + json.dumps({k: r[k] for k in ('unvouched', 'differences', 'rerun_exit')}) if bad else 'identical'}",
                  file=sys.stderr)
    killed = [r for r in results if r["ended"].startswith("killed")]
    summary = {
        "kill_trials": len(killed),
        "not_killed (point never reached; still compared)": len(results) - len(killed),
        "corrupt_or_lost_outputs": sum(bool(r["unvouched"]) or bool(r["differences"]) for r in results),
        "reruns_byte_identical": sum(not r["differences"] and r["rerun_exit"] == 0 for r in killed),
        "up_to_date_after_rerun": sum(r["up_to_date_after"] for r in killed),
        "clean_run_s": round(clean_s, 1),
        "output_files_compared": len(clean),
        "timestamp_fields_excluded": list(C.TIMESTAMP_FIELDS),
        "kills_by_point": dict(Counter(r["kill"].split(":")[0].split(" ")[0] for r in killed)),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"summary": summary, "trials": results}, indent=1) + "\n")
    print(json.dumps(summary, indent=1))
    return 0 if summary["corrupt_or_lost_outputs"] == 0 and summary["reruns_byte_identical"] == len(killed) else 1


if __name__ == "__main__":
    sys.exit(main())
