"""Import of solver exports: real Live Link captures, Faceshift-style files, and every kind of bad input."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from capture import channels as C
from capture.sim.export import write_take
from capture.sim.faults import FaultConfig
from capture.sim.performer import perform
from dataset.ingest.importer import ImportOptions, read_export
from dataset.ingest.names import ImportError_

LIVELINK = "data/livelink-neurosync/testset.csv"


@pytest.fixture(scope="module")
def solver_csv(tmp_path_factory):
    folder = tmp_path_factory.mktemp("take")
    write_take(perform("M1", 0, 12.0, seed=3, faults=FaultConfig(dropouts_per_minute=20)), folder)
    return folder / "solver.csv"


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def _write(path, rows):
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    path.write_text(buf.getvalue())
    return path


def test_real_livelink_capture_imports(shared):
    table, report = read_export(shared / LIVELINK)
    assert table.num_rows == 1218 and report.format == "livelink"
    assert len(report.channels_present) == 51 and report.tongue_kept
    assert 59 < report.fps_estimate < 61
    values = np.asarray(table.column("values").combine_chunks().flatten()).reshape(-1, 51)
    assert values[:, C.index_of("JawOpen")].max() > 10 and values.max() <= 100  # ARKit 0-1 scaled to 0-100


def test_second_real_capture_imports(shared):
    table, _ = read_export(shared / "data/livelink-neurosync/MySlate_166_iPhone_cal.csv")
    assert table.num_rows == 1848


def test_faceshift_export_imports_with_tracking_losses(solver_csv):
    table, report = read_export(solver_csv)
    assert report.format == "faceshift" and len(report.channels_present) == 51
    assert report.tracking_lost_rows > 0 and not table.column("tracking").to_numpy(zero_copy_only=False).all()


def test_columns_are_mapped_by_name_not_position(solver_csv, tmp_path):
    rows = _rows(solver_csv)
    order = [0, 1, 2] + list(range(len(rows[0]) - 1, 2, -1))
    shuffled = _write(tmp_path / "shuffled.csv", [[r[i] for i in order] for r in rows])
    a, _ = read_export(solver_csv)
    b, _ = read_export(shuffled)
    assert a.column("values").equals(b.column("values"))


def test_names_are_case_insensitive(shared, tmp_path):
    rows = _rows(shared / LIVELINK)
    rows[0] = [h.lower() for h in rows[0]]
    table, _ = read_export(_write(tmp_path / "lower.csv", rows))
    assert table.num_rows == 1218


def _bad(tmp_path, solver_csv, edit):
    rows = _rows(solver_csv)
    edit(rows)
    return _write(tmp_path / "bad.csv", rows)


J = 9 + C.index_of("JawOpen")  # timestamp, frame, tracking, 6 head pose columns, then the 51 of an M take
BAD = {
    "missing time column": (lambda r: [row.__setitem__(0, "x") if i == 0 else None for i, row in enumerate(r)],
                            "line 1: no time column"),
    "unknown name": (lambda r: r[0].__setitem__(J, "JawOpn"), f"line 1, column {J + 1}: unknown channel name 'JawOpn' for rig faceshift51 (did you mean 'JawOpen'?)"),
    "non-numeric": (lambda r: r[5].__setitem__(J, "abc"), "line 6, column JawOpen: 'abc' is not a number"),
    "non-finite": (lambda r: r[7].__setitem__(J, "inf"), "line 8, column JawOpen: non-finite value inf"),
    "non-monotonic": (lambda r: r[9].__setitem__(0, "1.0"), "line 10, column timestamp: earlier than the line before"),
    "duplicate time": (lambda r: r[9].__setitem__(0, r[8][0]), "line 10, column timestamp: duplicate time"),
    "truncated last row": (lambda r: r.__setitem__(-1, r[-1][:20]), "truncated row (20 of"),
    "outside the scale": (lambda r: r[4].__setitem__(J, "250"), "line 5, column JawOpen: value 250 is outside the 0-100 scale"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_export_names_file_line_and_column(solver_csv, tmp_path, case):
    edit, message = BAD[case]
    path = _bad(tmp_path, solver_csv, edit)
    with pytest.raises(ImportError_) as err:
        read_export(path)
    text = str(err.value)
    assert str(path) in text and message in text and "\n" not in text


def test_empty_and_header_only_files(tmp_path, solver_csv):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ImportError_, match="empty file"):
        read_export(empty)
    header = tmp_path / "header.csv"
    header.write_text(solver_csv.read_text().splitlines()[0] + "\n")
    with pytest.raises(ImportError_, match="no data rows"):
        read_export(header)


def test_binary_garbage_is_refused(tmp_path):
    junk = tmp_path / "junk.csv"
    junk.write_bytes(np.random.default_rng(0).bytes(200_000))
    with pytest.raises(ImportError_, match="binary data|not UTF-8|longer than"):
        read_export(junk)


def test_two_gigabyte_file_is_refused_without_reading_it(tmp_path):
    huge = tmp_path / "huge.csv"
    with open(huge, "wb") as fh:
        fh.write(b"timestamp,frame,tracking,JawOpen\n")
        fh.truncate(2 * 1024 ** 3)  # sparse: no disk, no memory
    with pytest.raises(ImportError_, match="more than import.max_bytes"):
        read_export(huge)


def test_recoverable_problems_are_counted(solver_csv, tmp_path):
    rows = _rows(solver_csv)
    rows[3][12] = ""  # a missing value: the row is dropped
    rows[4][13] = "nan"
    rows[6][12] = "101.5"  # just over the scale: clipped
    rows[7][14] = "-0.4"
    table, report = read_export(_write(tmp_path / "fixable.csv", rows), ImportOptions())
    assert report.nan_rows_dropped == 2 and report.values_clipped == 2
    assert table.num_rows == len(rows) - 3
    values = np.asarray(table.column("values").combine_chunks().flatten())
    assert values.min() >= 0 and values.max() <= 100


def _relabel(shared, tmp_path, fps, rows=None):
    """The real 60-fps-timecode capture with its Timecodes rewritten at `fps` (the same instants), first `rows` rows."""
    lines = (shared / LIVELINK).read_text().splitlines()[: None if rows is None else rows + 1]
    out = [lines[0]]
    for line in lines[1:]:
        code, rest = line.split(",", 1)
        h, m, s, ff = code.split(":")
        t = int(h) * 3600 + int(m) * 60 + int(s) + float(ff) / 60
        whole = int(t)
        out.append(f"{whole // 3600:02d}:{whole // 60 % 60:02d}:{whole % 60:02d}:{(t - whole) * fps:06.3f},{rest}")
    path = tmp_path / f"tc{fps}.csv"
    path.write_text("\n".join(out) + "\n")
    return path


@pytest.mark.parametrize("fps", [24, 25, 30, 50, 60])
def test_livelink_timecodes_at_any_standard_rate_read_as_the_same_instants(shared, tmp_path, fps):
    original, _ = read_export(shared / LIVELINK)
    table, report = read_export(_relabel(shared, tmp_path, fps))
    assert np.allclose(table.column("time").to_numpy(), original.column("time").to_numpy(), atol=1e-4)
    assert 59 < report.fps_estimate < 61


def test_livelink_take_under_a_second_is_refused_naming_the_setting(shared, tmp_path):
    short = _relabel(shared, tmp_path, 60, rows=30)  # 10:13:39:01.936 to :30.9: FF never wraps
    with pytest.raises(ImportError_) as err:
        read_export(short)
    assert str(err.value) == (f"{short}: column Timecode: cannot tell the timecodes' frame rate: their frame numbers "
                              "never wrap into a next second (a take under a second); set "
                              "import.livelink_timecode_fps to the take's timecode rate")
    table, _ = read_export(short, ImportOptions(livelink_timecode_fps=60))
    assert table.num_rows == 30


def test_livelink_frame_numbers_beyond_every_standard_rate_are_refused(shared, tmp_path):
    path = _relabel(shared, tmp_path, 100)
    with pytest.raises(ImportError_, match=r"tc100\.csv: column Timecode: cannot tell the timecodes' frame rate: "
                                           r"their frame numbers reach 99\.\d+, unlike any of 24, 25, 30, 48, 50, "
                                           r"60 fps; set import\.livelink_timecode_fps") as err:
        read_export(path)
    assert "\n" not in str(err.value)
