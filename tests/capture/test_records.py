"""Records read from take folders (session.json, rig.json): a FIFO or a deeply nested JSON ends in one error."""

from __future__ import annotations

import os
import threading

import pytest

from capture.records import read_json


def test_a_fifo_in_a_records_place_is_refused_without_waiting(tmp_path):
    fifo = tmp_path / "session.json"
    os.mkfifo(fifo)
    result: list = []
    reader = threading.Thread(target=lambda: result.append(pytest.raises(ValueError, read_json, fifo)), daemon=True)
    reader.start()
    reader.join(timeout=10)
    assert not reader.is_alive(), "read_json waited on a FIFO"
    assert "not a regular file" in str(result[0].value)


def test_json_nested_past_the_parsers_depth_is_one_error(tmp_path):
    path = tmp_path / "session.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="nested too deeply"):
        read_json(path)
