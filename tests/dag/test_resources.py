"""`resources:` per stage: parsed with one-line errors, and counted against -j by the local executor."""

from __future__ import annotations

import json
import textwrap

import pytest

from dag.resources import Resources, parse, parse_memory
from tests.conftest import a2f
from tests.dag.events import most_at_once, read_events

STEPS = '''
import json, time

def slow(params, ctx):
    with open(ctx.root / "events.jsonl", "a") as fh:
        fh.write(json.dumps({"start": time.time()}) + "\\n")
    time.sleep(0.6)
    with open(ctx.root / "events.jsonl", "a") as fh:
        fh.write(json.dumps({"end": time.time()}) + "\\n")
    ctx.outs[0].write_text(ctx.item)
'''


def test_resources_parse():
    assert parse({"cpus": 2, "gpus": 0.5, "memory": "2GB"}) == Resources(2.0, 0.5, 2 * 10**9)
    assert parse(None) == Resources() and parse_memory("512MiB") == 512 * 2**20


@pytest.mark.parametrize("raw, message", [({"cpus": 0}, "cpus: 0 is not a positive number"),
                                          ({"memory": "lots"}, "memory: 'lots' is not a size"),
                                          ({"disk": 1}, "unknown key 'disk'"), ([1], "expected a mapping")])
def test_bad_resources_are_one_line_spec_errors(tmp_path, raw, message):
    (tmp_path / "pipelines.yaml").write_text(json.dumps({"stages": {"s": {"cmd": "true", "outs": ["o"], "resources": raw}}}))
    proc = a2f(tmp_path, "status")
    assert proc.returncode == 2 and "stage 's'" in proc.stderr and message in proc.stderr


@pytest.mark.parametrize("cpus, expected", [(1, 2), (2, 1)])
def test_local_executor_counts_cpus_against_jobs(tmp_path, cpus, expected):
    (tmp_path / "steps.py").write_text(STEPS)
    (tmp_path / "pipelines.yaml").write_text(textwrap.dedent(f'''
    stages:
      slow:
        call: steps:slow
        foreach: [a, b, c, d]
        resources: {{cpus: {cpus}}}
        outs: ["out/${{item}}.txt"]
    '''))
    a2f(tmp_path, "run", "-j", "2", check=True, timeout=60)
    assert most_at_once(read_events(tmp_path)) == expected
