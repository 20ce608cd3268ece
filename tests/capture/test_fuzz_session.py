"""Fuzzed session.json: a Session or one SessionError line naming the field, never a traceback."""

from __future__ import annotations

from tests import fuzz as F


def test_fuzzed_session_json_gives_sessions_or_one_line_errors(tmp_path):
    tally = F.fuzz("session_json", 300, tmp_path)
    assert tally.failures == [], tally.failures[0]
    assert tally.inputs == 300 and tally.refused > 0 and tally.accepted > 0
