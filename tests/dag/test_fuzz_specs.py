"""Fuzzed pipelines.yaml and params.yaml: what `a2f status` reads gives a plan or one SpecError line."""

from __future__ import annotations

import pytest

from tests import fuzz as F


@pytest.mark.parametrize("reader", ["pipelines_yaml", "params_yaml", "dvc_yaml"])
def test_fuzzed_specs_give_plans_or_one_line_errors(reader, tmp_path):
    tally = F.fuzz(reader, 300, tmp_path)
    assert tally.failures == [], tally.failures[0]
    assert tally.inputs == 300 and tally.refused > 0 and tally.accepted > 0


def test_fuzzed_yaml_bombs_end_in_a_result_or_one_line_each(tmp_path):
    import resource

    tally = F.fuzz("yaml_bombs", 150, tmp_path)
    assert tally.failures == [], tally.failures[0]
    assert tally.refused > 0 and tally.accepted > 0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss < 2 << 20  # KiB: the test process never passed 2 GiB
