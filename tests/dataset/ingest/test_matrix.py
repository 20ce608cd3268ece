"""The matrix export family (names + frames x channels): the real FACEGOOD takes, and every malformed variant."""

from __future__ import annotations

import numpy as np
import pytest

from capture.rigs import make, read_names
from dataset.ingest.importer import read_export
from dataset.ingest.names import ImportError_
from tests.rig_takes import NAMES, write_take

FG = "data/facegood-1114"
RIG = make("toy6", NAMES)


def test_real_facegood_take_imports_in_rig_order(shared):
    names = read_names(shared / FG / "bs_name.npy")
    rig = make("facegood116", names)
    table, report = read_export(shared / FG / "bs_value" / "bs_value_1114_2_01.npy", rig=rig, fps=30,
                                names_path=shared / FG / "bs_name.npy")
    assert table.num_rows == 3295 and report.format == "matrix" and len(report.channels_present) == 116
    t = table.column("time").to_numpy()
    assert t[0] == 0 and t[-1] == pytest.approx(3294 / 30)  # frame k covers [k/30, (k+1)/30) from the audio's start
    values = np.asarray(table.column("values").combine_chunks().flatten()).reshape(-1, 116)
    raw = np.load(shared / FG / "bs_value" / "bs_value_1114_2_01.npy")
    assert np.allclose(values, np.clip(raw, 0, 1) * 100, atol=1e-3)  # 0-1 on the rig's scale, 0-100 inside


def test_npz_and_names_csv_import_the_same(tmp_path):
    values, names, _ = write_take(tmp_path, 0)
    a, _ = read_export(values, rig=RIG, fps=30, names_path=names)
    np.savez(tmp_path / "take.npz", names=np.load(names), values=np.load(values))
    b, _ = read_export(tmp_path / "take.npz", rig=RIG, fps=30)
    csv = tmp_path / "take.csv"
    csv.write_text(",".join(NAMES) + "\n" + "\n".join(",".join(f"{v:.9f}" for v in row) for row in np.load(values)) + "\n")
    c, report = read_export(csv, rig=RIG, fps=30)
    assert a.column("values").equals(b.column("values")) and report.format == "matrix"
    assert np.allclose(np.asarray(a.column("values").combine_chunks().flatten()),
                       np.asarray(c.column("values").combine_chunks().flatten()), atol=1e-4)


def _bad(tmp_path, values=None, names=None):
    v = tmp_path / "v.npy"
    n = tmp_path / "n.npy"
    np.save(v, np.zeros((30, 6)) + 0.5 if values is None else values, allow_pickle=True)
    np.save(n, np.array(NAMES) if names is None else names, allow_pickle=True)
    return v, n


CASES = {
    "shape": (lambda: dict(values=np.zeros((30, 6, 2))), r"v\.npy: expected a frames x channels matrix, got shape \(30, 6, 2\)$"),
    "non-finite": (lambda: dict(values=np.where(np.eye(30, 6) > 0, np.inf, 0.5)), r"v\.npy: frame 0, channel jaw_drop: non-finite value inf$"),
    "range": (lambda: dict(values=np.full((30, 6), 1.7)), r"v\.npy: frame 0, channel jaw_drop: value 1\.7 is outside the 0-1 scale$"),
    "object": (lambda: dict(values=np.array([[{"x": 1}] * 6] * 3, dtype=object)), r"v\.npy: holds a pickled or object array"),
    "names length": (lambda: dict(names=np.array(NAMES[:5])), r"n\.npy: 5 names for the 6 columns of v\.npy$"),
    "pickled names": (lambda: dict(names=np.array(NAMES, dtype=object)), r"n\.npy: not a plain names array"),
    "unknown name": (lambda: dict(names=np.array(NAMES[:5] + ["jaw_dorp"])), r"unknown channel name 'jaw_dorp' for rig toy6 \(did you mean 'jaw_drop'\?\)"),
    "text values": (lambda: dict(values=np.array([["a"] * 6] * 3)), r"v\.npy: values are <U1, expected numbers$"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_matrix_gives_one_line_error(tmp_path, case):
    make_args, message = CASES[case]
    v, n = _bad(tmp_path, **make_args())
    with pytest.raises(ImportError_, match=message) as err:
        read_export(v, rig=RIG, fps=30, names_path=n)
    assert "\n" not in str(err.value)


def test_matrix_without_frame_rate_is_refused(tmp_path):
    v, n = _bad(tmp_path)
    with pytest.raises(ImportError_, match=r"v\.npy: a matrix export has no timestamps: give its frame rate"):
        read_export(v, rig=RIG, names_path=n)


def test_npz_decoded_size_is_checked_from_its_header_before_decoding(tmp_path):
    import tracemalloc

    from dataset.ingest.matrix import read_matrix
    from tests import bombs as B

    bomb = B.npz_bomb(tmp_path / "bomb.npz", 400_000, 32)  # 102 MB of zeros, deflated to about 100 kB
    tracemalloc.start()
    try:
        with pytest.raises(ImportError_, match=r"bomb\.npz: its members declare 0\.10 GB uncompressed, "
                                               r"more than import\.max_bytes \(0\.05 GB\)$"):
            read_matrix(bomb, None, make("toy32", [f"c{i}" for i in range(32)]), max_bytes=50_000_000)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000


def test_export_and_audio_of_different_lengths_are_refused_naming_both(tmp_path):
    values, names, audio = write_take(tmp_path, 0, seconds=12)
    long = tmp_path / "long.npy"
    np.save(long, np.tile(np.load(values), (25, 1)))  # 300 s of frames for 12 s of audio
    with pytest.raises(ImportError_, match=rf"long\.npy: its 9000 frames at 30 fps last 300\.0 s, its audio {audio} 12\.0 s: "
                                           r"more than the 5\.0 s apart"):
        read_export(long, rig=RIG, fps=30, names_path=names, audio=audio)
    table, report = read_export(values, rig=RIG, fps=30, names_path=names, audio=audio)
    assert table.num_rows == 360 and report.audio_seconds == 12.0


@pytest.mark.parametrize("suffix", [".npy", ".npz"])
def test_a_transposed_matrix_is_named_so_before_its_length_is_checked(tmp_path, suffix):
    values, names, audio = write_take(tmp_path, 0, seconds=12)
    flipped = tmp_path / f"flipped{suffix}"
    if suffix == ".npy":
        np.save(flipped, np.load(values).T)  # channels x frames: 6 x 360
    else:
        np.savez(flipped, names=np.load(names), values=np.load(values).T)
    with pytest.raises(ImportError_) as err:
        read_export(flipped, rig=RIG, fps=30, names_path=names if suffix == ".npy" else None, audio=audio)
    assert str(err.value) == (f"{flipped}: shape 6 x 360 looks transposed (channels x frames): its 6 rows match the "
                              "6 channels, its 360 columns do not; save it as frames x channels")
