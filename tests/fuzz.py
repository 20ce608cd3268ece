"""Hypothesis-driven fuzzing of every reader of user input: the three export families, session.json,
pipelines.yaml, params.yaml, dvc.yaml, WAV headers and YAML bombs (aliases, merge keys, nesting). Inputs are valid
files bent out of shape; the only acceptable outcomes are a result or the project's own one-line error (an
exception marked user_facing, or a UserError).

Used by the tests (a few hundred inputs per reader) and bench/fuzz.py (10,000 or more per reader).
"""

from __future__ import annotations

import copy
import functools
import io
import json
import struct
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from hypothesis import strategies as st

FACESHIFT_HEADER = ["timestamp", "frame", "tracking", "JawOpen", "MouthSmile_L", "EyeBlink_L"]
LIVELINK_HEADER = ["Timecode", "BlendshapeCount", "JawOpen", "MouthSmileLeft", "EyeBlinkLeft"]

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**12, 10**12).map(str),
    st.floats(-5, 130).map(lambda v: f"{v:.3f}"),
    st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=8),
    st.sampled_from(["", " ", '"', '""', "nan", "NaN", "-", "1e400", "0x10", "00:00:01:02.5", "\ufeff", ",", "\r"]),
)


@dataclass
class Tally:
    """What a reader did with the inputs it was fed."""

    inputs: int = 0
    accepted: int = 0
    refused: int = 0
    slowest_s: float = 0.0
    failures: list[str] = field(default_factory=list)


def _one_line(exc: BaseException) -> bool:
    from dag.errors import UserError

    ours = isinstance(exc, UserError) or getattr(exc, "user_facing", False)
    text = str(exc)
    return bool(ours and text.strip() and "\n" not in text.strip() and "Traceback" not in text)


def check(tally: Tally, name: str, call: Callable[[], object]) -> None:
    """Run one reader call; anything but a result or the project's one-line error is recorded as a failure."""
    t0 = time.perf_counter()
    tally.inputs += 1
    try:
        call()
        tally.accepted += 1
    except Exception as exc:  # noqa: BLE001 - the point is to see every kind
        if _one_line(exc):
            tally.refused += 1
        else:
            where = "".join(traceback.format_exception(exc)[-3:])  # the innermost frames: where it escaped
            tally.failures.append(f"{name}: {type(exc).__name__}: {str(exc)[:200]}\n{where}")
    tally.slowest_s = max(tally.slowest_s, time.perf_counter() - t0)


def _csv(header: list[str], rows: list[list[str]], crlf: bool) -> bytes:
    end = "\r\n" if crlf else "\n"
    return (",".join(header) + end + "".join(",".join(r) + end for r in rows)).encode("utf-8", "surrogatepass")


@st.composite
def csv_export(draw, header: list[str]) -> bytes:
    """A Faceshift-style or Live Link CSV: a good header (sometimes bent), rows of good and bad cells."""
    head = list(header)
    if draw(st.booleans()):
        head = draw(st.permutations(head))
    if draw(st.integers(0, 4)) == 0:
        head = head[: draw(st.integers(0, len(head)))] + draw(st.lists(st.sampled_from(header + ["", "x", "timestamp"]), max_size=3))
    n = draw(st.integers(0, 12))
    good = draw(st.booleans())
    rows = []
    for i in range(n):
        width = len(head) if draw(st.integers(0, 5)) else draw(st.integers(0, len(head) + 2))
        if good and header[0] == "Timecode":  # Live Link: timecode, count, values 0-1
            row = [f"00:00:{i // 60:02d}:{i % 60:02d}.{i % 7:03d}", str(len(header) - 2)] + \
                  [f"{draw(st.floats(0, 1)):.4f}" for _ in range(max(0, width - 2))]
            row = row[:width]
            if draw(st.integers(0, 3)) == 0 and row:
                row[draw(st.integers(0, len(row) - 1))] = draw(cells)
        elif good:
            row = [f"{i / 30:.4f}", str(i), "1"] + [f"{draw(st.floats(0, 100)):.2f}" for _ in range(max(0, width - 3))]
            row = row[:width]
            if draw(st.integers(0, 3)) == 0 and row:
                row[draw(st.integers(0, len(row) - 1))] = draw(cells)
        else:
            row = [draw(cells) for _ in range(width)]
        rows.append(row)
    data = _csv(head, rows, draw(st.booleans()))
    if draw(st.integers(0, 6)) == 0:
        data = data[: draw(st.integers(0, len(data)))]
    if draw(st.integers(0, 10)) == 0:
        data = b"\xef\xbb\xbf" + data
    return data


@st.composite
def matrix_export(draw) -> tuple[str, bytes, bytes | None]:
    """A .npy/.npz values file and maybe a names file, of good, odd or hostile content."""
    frames = draw(st.integers(0, 20))
    width = draw(st.sampled_from([4, 4, 4, 0, 1, 3, 5, 6]))  # the toy rig has 4 channels
    kind = draw(st.sampled_from(["float64", "float64", "float32", "int16", "bool", "complex64", "U3", "object", "f2"]))
    values = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=frames * width,
                           max_size=frames * width))
    arr = np.array(values, dtype=np.float64).reshape(frames, width) if width else np.zeros((frames, 0))
    if draw(st.integers(0, 3)):
        arr = np.clip(np.nan_to_num(arr), 0, 1)
    if kind == "object":
        arr = arr.astype(object)
    elif kind != "float64":
        with np.errstate(all="ignore"):
            arr = arr.astype(kind)
    if draw(st.integers(0, 8)) == 0:
        arr = arr.reshape(-1) if draw(st.booleans()) else arr[None]
    buf = io.BytesIO()
    names_n = width if draw(st.integers(0, 4)) else draw(st.integers(0, 8))
    names = np.array([f"ch{i}" for i in range(names_n)] if draw(st.integers(0, 5)) else
                     draw(st.lists(st.text(max_size=4), min_size=names_n, max_size=names_n)) or ["a"])
    if draw(st.booleans()):
        np.save(buf, arr, allow_pickle=kind == "object")
        suffix = ".npy"
    else:
        parts = {"values": arr} if draw(st.booleans()) else {"weights": arr, "names": names}
        np.savez(buf, **parts)
        suffix = ".npz"
    data = buf.getvalue()
    if draw(st.integers(0, 8)) == 0:
        data = data[: draw(st.integers(0, len(data)))]
    if draw(st.integers(0, 8)) == 0 and data:
        i = draw(st.integers(0, len(data) - 1))
        data = data[:i] + bytes([draw(st.integers(0, 255))]) + data[i + 1:]
    nbuf = io.BytesIO()
    np.save(nbuf, names)
    return suffix, data, nbuf.getvalue() if draw(st.booleans()) else None


json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=False),
                      st.text(max_size=12), st.sampled_from(["../x", "/etc/passwd", "a/b", ".", "..", "solver.csv"]))
json_value = st.recursive(json_leaf, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                             st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                          max_leaves=8)

SESSION = {"take_id": "t", "subset": "F1", "actor_id": "F", "script": "", "face_region": "lower", "rig": "faceshift51",
           "split": None, "fps": 30.0, "camera": {"model": "x", "serial": ""}, "calibration": None,
           "audio": {"file": "audio.wav", "sample_rate": 48000, "channels": 1, "first_sample_time": 0.0, "xruns": 0,
                     "locked": False},
           "capture_start": 0.0, "capture_end": 1.0, "counts": {"frames": 30, "dropped_frames": 0, "audio_xruns": 0},
           "solver": "solver.csv", "video": {}, "source": "capture", "state": "complete", "schema_version": 3,
           "solver_time_shift_s": 0.0}


@st.composite
def session_json(draw) -> bytes:
    """session.json with fields removed, retyped or replaced, and sometimes not JSON at all."""
    doc = json.loads(json.dumps(SESSION))
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.sampled_from(sorted(doc) + ["audio.file", "counts.frames", "video.rgb", "extra"]))
        top, _, sub = key.partition(".")
        action = draw(st.sampled_from(["drop", "set"]))
        target = doc.get(top) if sub else doc
        name = sub or top
        if not isinstance(target, dict):
            continue
        if action == "drop":
            target.pop(name, None)
        else:
            target[name] = draw(json_value)
    text = json.dumps(doc).encode()
    if draw(st.integers(0, 6)) == 0:
        text = text[: draw(st.integers(0, len(text)))]
    if draw(st.integers(0, 10)) == 0:
        text = draw(st.binary(max_size=40))
    return text


yaml_scalar = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text(max_size=10),
                        st.sampled_from(["${item}", "${x.y}", "../out/", "/abs", "a b", "raw/*/*/", "${", "}"]))
yaml_value = st.recursive(yaml_scalar, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                               st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                          max_leaves=10)
STAGE_KEYS = ["desc", "call", "cmd", "foreach", "deps", "outs", "params", "extra"]


@st.composite
def pipelines_yaml(draw) -> str:
    """A pipelines.yaml of stage-shaped mappings with wrong types, bad paths, bad templates and bad calls."""
    import yaml

    stages = {}
    bases = [{"call": "fuzzstep:go", "outs": ["o{i}.txt"]},
             {"call": "fuzzstep:go", "foreach": {"glob": "in/*/"}, "deps": ["in/${item}/"], "outs": ["o{i}/${item}/"]},
             {"cmd": "echo ${item} {i}", "foreach": {"call": "fuzzstep:items"}, "outs": ["c{i}/${item}.txt"]}]
    for i in range(draw(st.integers(0, 3))):
        body = json.loads(json.dumps(draw(st.sampled_from(bases))).replace("{i}", str(i)))
        for key in draw(st.lists(st.sampled_from(STAGE_KEYS), max_size=2, unique=True)):
            body[key] = draw(st.one_of(yaml_value, st.sampled_from(
                ["fuzzstep:go", "no_such_module:f", "fuzzstep", "echo ${item}", [f"o{i}.txt"], ["o/${item}/"],
                 {"param": "xs"}, {"glob": "in/*/"}, {"call": "fuzzstep:items"}, ["in/"], ["p.a"]])))
        stages[draw(st.text(min_size=0, max_size=6)) if draw(st.integers(0, 5)) == 0 else f"s{i}"] = body
    doc = {"stages": stages} if draw(st.integers(0, 8)) else draw(yaml_value)
    text = yaml.safe_dump(doc, allow_unicode=True)
    if draw(st.integers(0, 8)) == 0:
        text = text[: draw(st.integers(0, len(text)))] + draw(st.sampled_from(["", ":", " [", "\t", "&a *b", "!!python/object:os.system"]))
    return text


DVC_STAGE_KEYS = ["cmd", "deps", "outs", "params", "metrics", "plots", "wdir", "vars", "foreach", "do", "matrix",
                  "always_changed", "frozen", "desc", "meta", "extra"]


@st.composite
def dvc_yaml(draw) -> str:
    """A dvc.yaml of DVC-shaped stages with wrong types, undefined or odd ${...}, bad foreach/matrix and paths."""
    import yaml

    bases = [{"cmd": "echo ${p.a} > o{i}.txt", "outs": ["o{i}.txt"], "params": ["p.a"]},
             {"foreach": "${xs}", "do": {"cmd": "echo ${item} > f{i}/${item}", "outs": ["f{i}/${item}"]}},
             {"foreach": {"k": {"v": 1}}, "do": {"cmd": "echo ${key} ${item.v}", "outs": ["d{i}/${key}"]}},
             {"matrix": {"a": [1, 2], "b": ["x"]}, "cmd": "echo ${item.a}", "outs": ["m{i}/${item.a}-${item.b}"]},
             {"cmd": ["a", "b"], "wdir": "in", "deps": ["../in/a"], "outs": [{"w{i}.txt": {"cache": False}}],
              "params": [{"extra.yaml": ["q"]}], "vars": [{"z": 1}]}]
    stages = {}
    for i in range(draw(st.integers(0, 3))):
        body = json.loads(json.dumps(draw(st.sampled_from(bases))).replace("{i}", str(i)))
        target = body["do"] if "do" in body and draw(st.booleans()) else body
        for key in draw(st.lists(st.sampled_from(DVC_STAGE_KEYS), max_size=2, unique=True)):
            target[key] = draw(st.one_of(yaml_value, st.sampled_from(
                ["${xs}", "${nope}", "${p}", "${xs[9]}", "../..", "/abs", [{"a": None}], {"a": []}, ["${item.zz}"],
                 [{"missing.yaml": None}], ["vars.yaml:nokey"], ["nofile.yaml"], ["bad.json"], "echo ${d}",
                 "echo \\${x} ${d.n}", "../in", ["../../x"], [{"../params.yaml": ["p.a"]}]])))
        stages[draw(st.text(min_size=0, max_size=6)) if draw(st.integers(0, 5)) == 0 else f"s{i}"] = body
    doc = {"stages": stages, "vars": [{"xs": ["a", "b"], "d": {"n": [1, [2]], "t": True}}, "vars.yaml"]} \
        if draw(st.integers(0, 8)) else draw(yaml_value)
    if isinstance(doc, dict) and draw(st.integers(0, 3)) == 0:
        doc[draw(st.sampled_from(["artifacts", "metrics", "plots", "datasets", "params", "vars", "bogus"]))] = draw(yaml_value)
    text = yaml.safe_dump(doc, allow_unicode=True)
    if draw(st.integers(0, 8)) == 0:
        text = text[: draw(st.integers(0, len(text)))] + draw(st.sampled_from(["", ":", " [", "\t", "&a *b", "${"]))
    return text


def read_dvc(tmp: Path, text: str) -> None:
    """What `a2f status` reads in a DVC repository: the text as ./dvc.yaml and as sub/dvc.yaml (paths relative to
    sub/, its own params.yaml), params.yaml, vars and params files, every item."""
    import shutil

    from dag import spec

    ws = Path(tempfile.mkdtemp(dir=tmp))
    try:
        (ws / "dvc.yaml").write_text(text, encoding="utf-8", errors="surrogatepass")
        (ws / "params.yaml").write_text("p: {a: 1}\n")
        (ws / "vars.yaml").write_text("v: 2\n")
        (ws / "extra.yaml").write_text("q: 3\n")
        (ws / "in").mkdir()
        (ws / "in" / "a").write_text("x")
        (ws / "bad.json").write_text("{nope")
        (ws / ".dvc").mkdir()
        (ws / "sub" / "in").mkdir(parents=True)
        for name in ("dvc.yaml", "vars.yaml", "extra.yaml", "bad.json"):
            (ws / "sub" / name).write_bytes((ws / name).read_bytes())
        (ws / "sub" / "params.yaml").write_text("p: {a: 4}\nxs: [c]\n")
        pipeline = spec.load(ws)
        for stage in pipeline.stages.values():
            spec.expand(pipeline, stage)
    finally:
        shutil.rmtree(ws, ignore_errors=True)


@functools.lru_cache(maxsize=1)
def _template_params() -> dict:
    """The pipeline template's params.yaml, parsed once (PyYAML's pure-Python parse of it costs ~40 ms a draw)."""
    import yaml

    from dag.cli import TEMPLATES as TEMPLATE_DIR

    return yaml.safe_load((TEMPLATE_DIR / "params.yaml").read_text())


@st.composite
def params_yaml(draw) -> str:
    """params.yaml for the real pipeline template: the template's keys with values replaced or removed."""
    import yaml

    doc = copy.deepcopy(_template_params())
    for _ in range(draw(st.integers(1, 4))):
        top = draw(st.sampled_from(sorted(doc) + ["extra"]))
        node = doc.get(top)
        if isinstance(node, dict) and node and draw(st.booleans()):
            sub = draw(st.sampled_from(sorted(node)))
            node[sub] = draw(yaml_value)
        elif draw(st.booleans()):
            doc.pop(top, None)
        else:
            doc[top] = draw(yaml_value)
    text = yaml.safe_dump(doc, allow_unicode=True)
    if draw(st.integers(0, 10)) == 0:
        text = text[: draw(st.integers(0, len(text)))]
    return text


@st.composite
def wav_file(draw) -> bytes:
    """A WAV header with each field drawn (sometimes sane), a data chunk of any length, maybe cut short."""
    fmt_tag = draw(st.sampled_from([1, 1, 3, 0, 2, 0xFFFE, 7]))
    channels = draw(st.sampled_from([1, 2, 0, 3, 65535]))
    rate = draw(st.sampled_from([48000, 44100, 16000, 0, 1, 2**31 - 1]))
    bits = draw(st.sampled_from([16, 16, 8, 24, 32, 0, 12]))
    block = max(1, channels * bits // 8)
    n = draw(st.integers(0, 400))
    body = draw(st.binary(min_size=0, max_size=64)) * (n // 64 + 1)
    body = body[: n * block]
    data_size = draw(st.sampled_from([len(body), 0, 2**32 - 1, len(body) + 7]))
    riff_size = draw(st.sampled_from([36 + len(body), 0, 2**32 - 1]))
    fmt_size = draw(st.sampled_from([16, 16, 18, 40, 0]))
    fmt = struct.pack("<HHIIHH", fmt_tag, channels, rate, rate * block & 0xFFFFFFFF, block & 0xFFFF, bits)
    fmt = fmt + b"\0" * max(0, fmt_size - 16)
    data = (b"RIFF" + struct.pack("<I", riff_size) + b"WAVE" + b"fmt " + struct.pack("<I", fmt_size) + fmt[:max(fmt_size, 0)]
            + b"data" + struct.pack("<I", data_size) + body)
    if draw(st.integers(0, 4)) == 0:
        data = data[: draw(st.integers(0, len(data)))]
    return data


@st.composite
def yaml_bomb(draw) -> tuple[str, str]:
    """(file, text): params.yaml, a dvc.yaml stage's meta or pipelines.lock holding a YAML bomb of drawn size:
    nested aliases, merge keys, an aliased long string, an alias inside itself, or deep nesting."""
    kind = draw(st.sampled_from(["nested", "merge", "string", "recursive", "deep"]))
    levels, fan = draw(st.integers(1, 14)), draw(st.integers(1, 12))
    if kind == "nested":
        lines = [f"l0: &l0 [{', '.join(['lol'] * fan)}]"] + [
            f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * fan)}]" for i in range(1, levels + 1)]
    elif kind == "merge":
        lines = ["m0: &m0 {a: 1, b: 2}"] + [
            f"m{i}: &m{i} {{<<: [{', '.join([f'*m{i - 1}'] * fan)}], k{i}: {i}}}" for i in range(1, levels + 1)]
    elif kind == "string":
        lines = [f"s0: &s0 {'x' * draw(st.integers(1, 200_000))}"] + [
            f"s{i}: &s{i} [{', '.join([f'*s{i - 1}'] * fan)}]" for i in range(1, levels + 1)]
    elif kind == "recursive":
        lines = [draw(st.sampled_from(["r: &r [*r]", "r: &r {a: *r}", "r: &r {a: [1, {b: *r}]}"]))]
    else:
        depth = draw(st.integers(50, 3000))
        lines = ["d: " + "[" * depth + "]" * depth]
    body = "".join(f"  {line}\n" for line in lines)
    file = draw(st.sampled_from(["params.yaml", "dvc.yaml", "pipelines.lock"]))
    if file == "dvc.yaml":
        return file, "stages:\n  s:\n    cmd: echo hi\n    meta:\n" + "".join(f"    {line}\n" for line in lines)
    if file == "pipelines.lock":
        return file, "schema: 1\nstages: {}\nbomb:\n" + body
    return file, "bomb:\n" + body


def read_bomb(tmp: Path, value: tuple[str, str]) -> None:
    """The reader of a bomb's file, as `a2f status` calls it: the pipeline for params.yaml and dvc.yaml, the lock."""
    file, text = value
    if file == "dvc.yaml":
        return read_dvc(tmp, text)
    if file == "params.yaml":
        return read_spec(tmp, params=text)
    import shutil

    from dag.lockfile import Lockfile

    ws = Path(tempfile.mkdtemp(dir=tmp))
    try:
        (ws / "pipelines.lock").write_text(text)
        Lockfile(ws)
    finally:
        shutil.rmtree(ws, ignore_errors=True)


STEPS = '''
def go(params, ctx):
    pass

def items(params, root):
    return ["a", "b"]
'''


def _workspace(tmp: Path, pipelines: str | None, params: str | None) -> Path:
    from dag.cli import TEMPLATES as TEMPLATE_DIR

    ws = Path(tempfile.mkdtemp(dir=tmp))
    (ws / "pipelines.yaml").write_text(pipelines if pipelines is not None else (TEMPLATE_DIR / "pipelines.yaml").read_text(),
                                       encoding="utf-8", errors="surrogatepass")
    if params is not None:
        (ws / "params.yaml").write_text(params, encoding="utf-8", errors="surrogatepass")
    (ws / "fuzzstep.py").write_text(STEPS)
    for d in ("in/a", "in/b", "raw/F1/t1"):
        (ws / d).mkdir(parents=True)
    return ws


def read_spec(tmp: Path, pipelines: str | None = None, params: str | None = None) -> None:
    """What `a2f status` reads: pipelines.yaml and params.yaml, and every stage's items."""
    import shutil

    from dag import spec

    ws = _workspace(tmp, pipelines, params)
    try:
        pipeline = spec.load(ws)
        for stage in pipeline.stages.values():
            spec.expand(pipeline, stage)
    finally:
        shutil.rmtree(ws, ignore_errors=True)


def read_file(tmp: Path, data: bytes, name: str, reader: Callable[[Path], object]) -> None:
    """Write `data` to a fresh file `name` and hand its path to `reader`."""
    folder = Path(tempfile.mkdtemp(dir=tmp))
    path = folder / name
    path.write_bytes(data)
    try:
        reader(path)
    finally:
        import shutil

        shutil.rmtree(folder, ignore_errors=True)


def read_csv_export(path: Path) -> object:
    """The CSV export reader, as `import` and `add-take` call it."""
    from dataset.ingest.importer import read_export

    return read_export(path)


def read_matrix_pair(tmp: Path, suffix: str, data: bytes, names: bytes | None) -> None:
    """The matrix family reader: values file plus an optional names file, at 30 FPS, for a 4-channel rig."""
    from capture.rigs import make
    from dataset.ingest.importer import read_export

    folder = Path(tempfile.mkdtemp(dir=tmp))
    try:
        (folder / f"values{suffix}").write_bytes(data)
        names_path = None
        if names is not None:
            names_path = folder / "names.npy"
            names_path.write_bytes(names)
        rig = make("toy4", [f"ch{i}" for i in range(4)])
        read_export(folder / f"values{suffix}", rig=rig, fps=30.0, names_path=names_path)
    finally:
        import shutil

        shutil.rmtree(folder, ignore_errors=True)


def read_session(path: Path) -> object:
    """session.json as every stage reads it."""
    from capture.session import Session

    if path.name != "session.json":
        path = path.rename(path.with_name("session.json"))
    return Session.read(path.parent)


def read_wav(path: Path) -> object:
    """Audio as align and infer read it, and the recorder's repair check."""
    from capture.wav import check_repairable
    from dataset.audio import read_mono

    read_mono(path)
    return check_repairable(path)


READERS: dict[str, tuple] = {
    "faceshift_csv": (csv_export(FACESHIFT_HEADER), lambda tmp, d: read_file(tmp, d, "solver.csv", read_csv_export)),
    "livelink_csv": (csv_export(LIVELINK_HEADER), lambda tmp, d: read_file(tmp, d, "take.csv", read_csv_export)),
    "matrix_npy_npz": (matrix_export(), lambda tmp, v: read_matrix_pair(tmp, *v)),
    "session_json": (session_json(), lambda tmp, d: read_file(tmp, d, "session.json", read_session)),
    "pipelines_yaml": (pipelines_yaml(), lambda tmp, t: read_spec(tmp, pipelines=t)),
    "params_yaml": (params_yaml(), lambda tmp, t: read_spec(tmp, params=t)),
    "dvc_yaml": (dvc_yaml(), read_dvc),
    "wav_header": (wav_file(), lambda tmp, d: read_file(tmp, d, "audio.wav", read_wav)),
    "yaml_bombs": (yaml_bomb(), read_bomb),
}


def fuzz(name: str, n: int, tmp: Path, seed: int = 0) -> Tally:
    """Feed reader `name` `n` generated inputs (reproducible for a given seed); returns the tally."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as fixed_seed

    strategy, feed = READERS[name]
    tally = Tally()

    @fixed_seed(seed)
    @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def feed_one(value):
        check(tally, name, lambda: feed(tmp, value))

    feed_one()
    return tally
