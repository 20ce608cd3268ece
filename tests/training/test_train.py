"""Training: resume after a kill equals an uninterrupted run; DDP with 2 gloo processes; checkpoints are safe."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest
import torch

from tests.conftest import REPO, a2f
from training import checkpoint as ckpt

ARGS = ["--model", "bilstm_attn", "--hidden", "8", "--subsets", "F1,F2", "--epochs", "4", "--lr", "0.003",
        "--threads", "1", "--max-runs", "12"]


def _weights(path):
    return ckpt.load(path)["model"]


def test_killed_training_resumes_to_the_same_result(tiny_shards, tmp_path):
    ws = tmp_path
    straight = tmp_path / "straight"
    a2f(ws, "train", "--shards", str(tiny_shards), "--out", str(straight), *ARGS, check=True, timeout=300)
    resumed = tmp_path / "resumed"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "dag.cli", "-C", str(ws), "train", "--shards", str(tiny_shards),
                             "--out", str(resumed), *ARGS], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not ((resumed / "last.pt").exists() and ckpt.load(resumed / "last.pt")["epoch"] >= 2):
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert ckpt.load(resumed / "last.pt")["epoch"] < 4
    again = a2f(ws, "train", "--shards", str(tiny_shards), "--out", str(resumed), *ARGS, check=True, timeout=300)
    assert "resumed from" in again.stdout
    a, b = _weights(straight / "last.pt"), _weights(resumed / "last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert ckpt.load(straight / "last.pt")["history"] == ckpt.load(resumed / "last.pt")["history"]


def test_ddp_with_two_gloo_processes_keeps_ranks_in_step(tiny_shards, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port",
                           "29517", "-m", "dag.cli", "-C", str(tmp_path), "train", "--shards", str(tiny_shards),
                           "--out", str(tmp_path / "ddp"), *ARGS[:-4], "--epochs", "2", "--max-runs", "12"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # two processes share the pipe: a rank's summary may follow the other's output on the same line
    summaries = [json.loads(m) for m in re.findall(r'\{"best_val"[^{}]*\}', proc.stdout)]
    assert sorted(s["rank"] for s in summaries) == [0, 1] and {s["world"] for s in summaries} == {2}
    assert len({s["weights_sha"] for s in summaries}) == 1  # gradients were all-reduced


def test_checkpoints_refuse_pickled_objects(tmp_path):
    evil = tmp_path / "evil.pt"
    torch.save({"format": "a2f-checkpoint", "version": 1, "payload": object()}, evil)
    with pytest.raises(ckpt.CheckpointError, match="not a readable a2f checkpoint"):
        ckpt.load(evil)
