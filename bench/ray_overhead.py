"""Overhead per item of the Ray executor against local worker processes, on the same workload in one command:
trivial items (a stage that writes one small file), import items (a real stage on external takes) and, throughput-wise, one node against two nodes of one CPU
each (a real Ray cluster on loopback, as in tests/dag/test_ray.py).

    python bench/ray_overhead.py --items 40      # about 2 minutes on 2 cores
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NODE = {"num_cpus": 1, "object_store_memory": 80 * 2**20, "node_ip_address": "127.0.0.1"}
STEPS = "def touch(params, ctx):\n    ctx.outs[0].write_text(ctx.item)\n\n" \
        "def busy(params, ctx):\n    import time\n    t = time.process_time() + 0.5\n" \
        "    while time.process_time() < t:\n        pass\n    ctx.outs[0].write_text(ctx.item)\n"


def workspace(root: Path, items: int, func: str) -> Path:
    """A toy workspace of `items` items of stage `func`."""
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir(parents=True)
    (root / "steps.py").write_text(STEPS)
    values = ", ".join(f"i{k:03d}" for k in range(items))
    (root / "pipelines.yaml").write_text(f"stages:\n  s:\n    call: steps:{func}\n    foreach: [{values}]\n"
                                         f"    outs: [\"out/${{item}}.txt\"]\n")
    return root


def import_workspace(root: Path, takes: int) -> Path:
    """A workspace of `takes` external 8 s takes (a toy rig's matrix export and audio): its import items are real work."""
    sys.path.insert(0, str(REPO))
    from tests.rig_takes import write_take

    shutil.rmtree(root, ignore_errors=True)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    subprocess.run([sys.executable, "-m", "dag.cli", "init", str(root), "--no-simulator"], check=True, env=env,
                   capture_output=True)
    for k in range(takes):
        values, names, audio = write_take(root.parent / f"{root.name}-export-{k}", k)
        subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(root), "add-take", "--solver", str(values),
                        "--channel-names", str(names), "--audio", str(audio), "--rig", "toy6", "--fps", "30",
                        "--mouth", "jaw_drop", "--subset", "X1", "--take", f"t{k:03d}"], check=True, env=env,
                       capture_output=True)
    return root


def timed_run(ws: Path, *args: str) -> float:
    """Wall seconds of one `a2f run` (everything stale)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", *args], capture_output=True, text=True,
                          env=env, timeout=900)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--items", type=int, default=40)
    args = ap.parse_args()
    from ray.cluster_utils import Cluster

    rows = {}
    with tempfile.TemporaryDirectory(prefix="a2f-ray-") as tmp:
        base = Path(tmp)
        cluster = Cluster(initialize_head=True, head_node_args={**NODE, "include_dashboard": False})
        try:
            cluster.wait_for_nodes()
            for func in ("touch", "busy"):
                local = timed_run(workspace(base / f"local-{func}", args.items, func), "-j", "1")
                one = timed_run(workspace(base / f"ray1-{func}", args.items, func), "--executor", "ray", "--address", cluster.address)
                rows[func] = {"local_j1_s": local, "ray_1_node_s": one}
            imports = {"local_j1_s": timed_run(import_workspace(base / "imp-local", args.items // 2), "import", "-j", "1"),
                       "ray_1_node_s": timed_run(import_workspace(base / "imp-ray", args.items // 2), "import",
                                                 "--executor", "ray", "--address", cluster.address)}
            second = cluster.add_node(**NODE)
            cluster.wait_for_nodes()
            for func in ("touch", "busy"):
                rows[func]["ray_2_nodes_s"] = timed_run(workspace(base / f"ray2-{func}", args.items, func), "--executor",
                                                        "ray", "--address", cluster.address)
            assert second
        finally:
            cluster.shutdown()
    n = args.items
    m = n // 2
    print(f"import: {m} external takes; local -j 1 {imports['local_j1_s']:.1f} s ({1000 * imports['local_j1_s'] / m:.0f} ms/item), "
          f"Ray 1 node {imports['ray_1_node_s']:.1f} s ({1000 * imports['ray_1_node_s'] / m:.0f} ms/item)")
    rows["import"] = imports
    for func, r in ((k, v) for k, v in rows.items() if k != "import"):
        print(f"{func:>5}: {n} items; local -j 1 {r['local_j1_s']:.1f} s ({1000 * r['local_j1_s'] / n:.0f} ms/item), "
              f"Ray 1 node {r['ray_1_node_s']:.1f} s ({1000 * r['ray_1_node_s'] / n:.0f} ms/item), "
              f"Ray 2 nodes {r['ray_2_nodes_s']:.1f} s ({1000 * r['ray_2_nodes_s'] / n:.0f} ms/item; "
              f"{r['ray_1_node_s'] / r['ray_2_nodes_s']:.2f}x one node)")
    out = REPO / "bench" / "results" / "ray_overhead.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"items": n, "runs": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
