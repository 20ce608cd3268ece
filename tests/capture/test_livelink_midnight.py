"""A live take across midnight: the frame time's frame number is a timecode (frames since midnight) and wraps to 0;
the capture, its CSV and import run on into the next day, in order, with no gap and no duplicate."""

from __future__ import annotations

import numpy as np
import pytest

from capture import livelink_proto as P
from capture.livelink_track import Tracker, unwrap

from .test_livelink_live import DAY, _capture, _import_csv, _import_live, _packet, _real_frames, needs_real


@needs_real
def test_a_take_from_2_s_before_midnight_runs_on_into_the_next_day(tmp_path) -> None:
    real = _real_frames()[:240]  # 4 s at 60 fps
    frames = [(f - real[0][0] + DAY - 120, sub, values) for f, sub, values in real]  # 23:59:58:00 on
    k = next(i for i, (f, _, _) in enumerate(frames) if f >= DAY)  # the first frame of the next day
    order = list(range(240))
    order[k - 1], order[k] = order[k], order[k - 1]  # the last frame of the day arrives after the first of the next
    order.insert(k + 1, k)  # and the first of the next day twice
    session, _, _ = _capture(tmp_path, order, frames=frames, whole_audio=False)
    c = session.counts
    assert (c.frames, c.dropped_frames, c.duplicated_packets, c.reordered_packets) == (240, 0, 1, 1)
    codes = [line.split(",", 1)[0] for line in (tmp_path / "live" / "solver.csv").read_text().splitlines()[1:]]
    assert codes[0].startswith("23:59:58:00.") and codes[k - 1].startswith("23:59:59:59.")
    assert codes[k].startswith("00:00:00:00.") and all(code.startswith("00:00:0") for code in codes[k:])
    span = (frames[-1][0] + frames[-1][1] - frames[0][0] - frames[0][1] + 1) / 60  # the real take's numbers drift
    assert 4.0 < span < 4.1 and session.capture_end - session.capture_start == pytest.approx(span, abs=0.002)
    live = _import_live(tmp_path / "live")
    t = live.column("time").to_numpy()
    assert live.num_rows == 240 and np.all(np.diff(t) > 0.5 / 60) and np.all(np.diff(t) < 1.5 / 60)
    assert t[0] + session.solver_time_shift_s == pytest.approx(session.capture_start, abs=2e-6)  # the shift's times
    ref = _import_csv()
    np.testing.assert_array_max_ulp(np.array(live.column("values").to_pylist(), np.float32),
                                    np.array(ref.column("values").to_pylist()[:240], np.float32), maxulp=1)


def test_unwrap_puts_a_frame_number_on_the_nearest_day() -> None:
    assert unwrap(3, DAY, None) == 3
    assert unwrap(3, DAY, DAY - 2) == DAY + 3  # past midnight
    assert unwrap(DAY - 1, DAY, DAY + 3) == DAY - 1  # late, from the day before
    assert unwrap(DAY - 1, DAY, 2) == -1  # late, before the first kept one
    assert unwrap(10, DAY, 2 * DAY + 5) == 2 * DAY + 10  # a second midnight


def test_the_tracker_counts_a_late_frame_of_the_day_before_in_place() -> None:
    values = np.zeros(P.COUNT, np.float32)
    tracker = Tracker()
    decisions = [tracker.offer(0.0, P.decode(_packet(f, 0.0, values))) for f in (DAY - 2, 0, DAY - 1, 1, 0)]
    assert decisions == ["kept", "kept", "reordered", "kept", "duplicate"]
    assert [f.frame for _, f in tracker.ordered()] == [DAY - 2, DAY - 1, DAY, DAY + 1] and tracker.dropped() == 0


def test_times_run_on_past_midnight_as_import_reads_them(tmp_path) -> None:
    from dataset.ingest.importer import parse_timecode

    numbers = [DAY - 2, DAY - 1, DAY, DAY + 1, 2 * DAY - 1, 2 * DAY]
    codes = np.array([P.timecode(f, 0.5, 60, 1) for f in numbers], dtype=object)
    back = parse_timecode(codes, 0.0, tmp_path / "solver.csv")
    ours = P.unwrap_days([P.csv_seconds(f, 0.5, 60, 1) for f in numbers])
    assert ours.tolist() == pytest.approx(back.tolist(), abs=1e-9)
    assert ours[2] - ours[1] == pytest.approx(1 / 60) and ours[-1] - ours[0] == pytest.approx((DAY + 2) / 60)
