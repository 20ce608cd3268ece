"""The Ray executor on a real two-node cluster on loopback (a head and a second node, one CPU each): the same outputs
and lock as local processes, a node lost mid-item retried elsewhere, and no more tasks at once than CPUs."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

from tests import campaign as C
from tests.dag.events import most_at_once as _most_at_once
from tests.dag.events import read_events as _events
from tests.conftest import REPO, a2f

NODE = {"num_cpus": 1, "object_store_memory": 80 * 2**20, "node_ip_address": "127.0.0.1"}

STEPS = '''
import json, os, time

def slow(params, ctx):
    import ray
    node = ray.get_runtime_context().get_node_id() if ray.is_initialized() else "local"
    with open(ctx.root / "events.jsonl", "a") as fh:
        fh.write(json.dumps({"item": ctx.item, "node": node, "start": time.time()}) + "\\n")
    time.sleep(float(params["slow"]["seconds"]))
    with open(ctx.root / "events.jsonl", "a") as fh:
        fh.write(json.dumps({"item": ctx.item, "node": node, "end": time.time()}) + "\\n")
    ctx.outs[0].write_text(ctx.item * 3)
'''


def _pipeline(cpus: int = 1, items: int = 4) -> str:
    return textwrap.dedent(f'''
    params:
      slow: {{seconds: 1.5}}
    stages:
      slow:
        call: steps:slow
        foreach: [{", ".join(f"i{k}" for k in range(items))}]
        params: [slow.seconds]
        resources: {{cpus: {cpus}}}
        outs: ["out/${{item}}.txt"]
    ''')


@pytest.fixture(scope="module")
def cluster():
    """A head and one more node, one CPU each, on 127.0.0.1 (skips naming why if Ray cannot start)."""
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install -e .[ray])")
    from ray.cluster_utils import Cluster

    try:
        c = Cluster(initialize_head=True, head_node_args={**NODE, "include_dashboard": False})
        second = c.add_node(**NODE)
        c.wait_for_nodes()
    except Exception as exc:  # noqa: BLE001 - any reason Ray cannot start here
        pytest.skip(f"Ray cannot start a cluster here: {type(exc).__name__}: {exc}")
    assert ray  # imported for the skip
    yield c, second
    c.shutdown()


def _toy(tmp_path, cpus=1, items=4):
    ws = tmp_path / "ws"
    ws.mkdir(parents=True)
    (ws / "pipelines.yaml").write_text(_pipeline(cpus, items))
    (ws / "steps.py").write_text(STEPS)
    return ws


def _run_in_background(ws, c, seconds: float, started) -> subprocess.Popen:
    """`a2f run --executor ray` on a 2-item toy pipeline of `seconds` per item, returned once `started(events)`."""
    (ws / "pipelines.yaml").write_text(_pipeline(1, 2).replace("seconds: 1.5", f"seconds: {seconds}"))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", "--executor", "ray", "--address",
                             c.address], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not ((ws / "events.jsonl").exists() and started(_events(ws))):
        assert time.monotonic() < deadline and proc.poll() is None, "the items never started as expected"
        time.sleep(0.1)
    return proc


def test_pipeline_on_ray_gives_the_local_outputs_and_lock(cluster, campaign_template, campaign_clean, tmp_path):
    c, _ = cluster
    remote = C.copy_workspace(campaign_template, tmp_path / "remote")
    proc = C.cli(remote, "run", "--executor", "ray", "--address", c.address)
    assert proc.returncode == 0, proc.stderr
    assert C.differences(campaign_clean, C.outputs(remote)) == []  # a local run's outputs (-j 2) of the same template


def test_no_more_tasks_at_once_than_cpus(cluster, tmp_path):
    c, _ = cluster
    ws = _toy(tmp_path, cpus=1, items=4)
    a2f(ws, "run", "--executor", "ray", "--address", c.address, check=True, timeout=120)
    assert _most_at_once(_events(ws)) == 2  # two nodes of one CPU
    ws2 = _toy(tmp_path / "one", cpus=1, items=3)
    a2f(ws2, "run", "--executor", "ray", "--address", c.address, "-j", "1", check=True, timeout=120)
    assert _most_at_once(_events(ws2)) == 1  # -j 1: a budget of one CPU


def test_an_item_no_node_can_hold_fails_in_one_line(cluster, tmp_path):
    c, _ = cluster
    ws = _toy(tmp_path, cpus=2, items=1)
    proc = a2f(ws, "run", "--executor", "ray", "--address", c.address, timeout=120)
    assert proc.returncode == 1 and "asks for 2 CPUs; the largest node of the cluster has 1" in proc.stderr


def test_a_stage_failure_is_not_retried(cluster, tmp_path):
    c, _ = cluster
    ws = _toy(tmp_path, items=1)
    (ws / "steps.py").write_text(STEPS.replace("    time.sleep(", "    raise ValueError('data/x.csv line 3: bad')\n    time.sleep("))
    proc = a2f(ws, "run", "--executor", "ray", "--address", c.address, timeout=120)
    assert proc.returncode == 1 and "data/x.csv line 3: bad" in proc.stderr and "retry" not in proc.stderr
    assert len(_events(ws)) == 1


def test_an_item_lost_with_its_node_is_retried_on_the_head(cluster, tmp_path):
    c, second = cluster
    ws = _toy(tmp_path, items=2)
    proc = _run_in_background(ws, c, 4, lambda events: any(e["node"] == second.node_id for e in events))
    c.remove_node(second)  # its raylet and workers die, as with a lost machine
    out, err = proc.communicate(timeout=120)
    c.add_node(**NODE)  # for whatever runs after
    assert proc.returncode == 0, err
    assert "retry 1/3" in err and "retried" in err  # in the log and the timing table
    assert sorted(p.read_text() for p in (ws / "out").iterdir()) == ["i0i0i0", "i1i1i1"]
    assert not list((ws / "out").glob(".*"))


def test_ctrl_c_cancels_the_tasks_in_flight(cluster, tmp_path):
    import signal

    c, _ = cluster
    ws = _toy(tmp_path, items=2)
    seconds = 4.0
    proc = _run_in_background(ws, c, seconds, lambda events: len(events) >= 2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err
    time.sleep(seconds + 1)  # past the items' own end: a task still running would write its end event now
    assert not any("end" in e for e in _events(ws)) and not (ws / "out").exists()


HOLD = '''
import json, os, time

def hold(params, ctx):
    with open(ctx.root / "events.jsonl", "a") as fh:
        fh.write(json.dumps({"item": ctx.item, "node": "", "start": time.time()}) + "\\n")
    deadline = time.time() + 120
    while ctx.item != "a" and (ctx.root / "hold").exists() and time.time() < deadline:
        time.sleep(0.1)
    ctx.outs[0].write_text(ctx.item)
'''


def test_a_lost_head_ends_the_run_in_one_line_and_the_next_run_finishes(tmp_path):
    """The head's GCS killed mid-run: one a2f line well before Ray's own 60 s limit, the finished item kept in the
    lock, and the next run (locally) runs only what was stopped."""
    pytest.importorskip("ray", reason="ray is not installed (pip install -e .[ray])")
    from ray.cluster_utils import Cluster

    from dag.ray_executor import LOST_AFTER

    c = Cluster(initialize_head=True, head_node_args={**NODE, "num_cpus": 2, "include_dashboard": False})
    try:
        ws = tmp_path / "ws"
        ws.mkdir()
        (ws / "steps.py").write_text(HOLD)
        (ws / "hold").write_text("")
        (ws / "pipelines.yaml").write_text(textwrap.dedent('''
        stages:
          hold:
            call: steps:hold
            foreach: [a, b, c]
            outs: ["out/${item}.txt"]
        '''))
        env = dict(os.environ, PYTHONPATH=str(REPO))
        proc = subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "run", "--executor", "ray", "--address",
                                 c.address], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 90
        while not ((ws / "out" / "a.txt").exists() and {e["item"] for e in _events(ws)} >= {"a", "b"}):
            assert time.monotonic() < deadline and proc.poll() is None, "the items never started"
            time.sleep(0.1)
        time.sleep(1.0)  # a's result reaches the driver and its lock line
        killed = time.monotonic()
        c.head_node.kill_gcs_server()
        _, err = proc.communicate(timeout=120)
        took = time.monotonic() - killed
    finally:
        c.shutdown()
    last = err.strip().splitlines()[-1]
    assert proc.returncode == 1 and "Traceback" not in err, err
    assert last.startswith("a2f: error: lost the Ray cluster") and "lock kept" in last, last
    assert took < LOST_AFTER + 30, took  # Ray alone ended the process after 61 s with its own message
    (ws / "hold").unlink()
    again = a2f(ws, "run", "--executor", "local", timeout=120)
    assert again.returncode == 0, again.stderr
    starts = [e["item"] for e in _events(ws) if "start" in e]
    assert starts.count("a") == 1  # kept: not run again
    assert sorted(p.read_text() for p in (ws / "out").iterdir()) == ["a", "b", "c"]
