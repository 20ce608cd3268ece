"""Fuzzed exports and WAV files give a result or one project error line, never a traceback (bench/fuzz.py runs 10k+)."""

from __future__ import annotations

import pytest

from tests import fuzz as F


@pytest.mark.parametrize("reader", ["faceshift_csv", "livelink_csv", "matrix_npy_npz", "wav_header"])
def test_fuzzed_inputs_give_results_or_one_line_errors(reader, tmp_path):
    tally = F.fuzz(reader, 300, tmp_path)
    assert tally.failures == [], tally.failures[0]
    assert tally.inputs == 300 and tally.refused > 0
