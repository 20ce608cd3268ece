"""Resource bombs through the real CLI: small files claiming huge sizes fed to every reader of outside input.

Compressed exports (.npz), lying .npy headers, CSVs with hours of rows or thousands of columns, audio 25x longer
than its take or whose header claims terabytes, lying and truncated WAV headers, YAML alias bombs (params.yaml,
catalog.yaml, pipelines.yaml, dvc.yaml), an oversized session.json: each through `a2f add-take`, `a2f
attach-solver`, `a2f run` or `a2f status` in a subprocess (under RLIMIT_AS, so a bomb that gets through cannot
eat the machine). Each must be refused, end in one line with no traceback, within TIME_LIMIT_S, and peak RSS
(getrusage RUSAGE_CHILDREN of a wrapper whose only child is the command) under the bound: the same command's
peak on a good 12 s take, plus 4x that take's decoded size, plus SLACK_MB.

    python bench/bombs.py            # about 2 minutes; writes bench/results/bombs.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from tests import bombs as B  # noqa: E402
from tests.rig_takes import NAMES, write_take  # noqa: E402

TIME_LIMIT_S = 60.0
ADDRESS_SPACE = 6 << 30  # RLIMIT_AS per command; a good command maps about 1.5 GB
SLACK_MB = 32  # allocator and import noise over the good take's peak
TAKE_S, RATE = 12, 16000
ENV = dict(os.environ, PYTHONPATH=str(REPO))
CODE = [REPO]  # the checkout the commands run from (--code)


def _a2f(ws: Path, *args: str) -> list[str]:
    return B.a2f_args(ws, *args)


class Bench:
    """A workspace with one good take, fresh copies of it per case, and the good commands' peaks."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.files = root / "files"
        self.values, self.names, self.audio = write_take(self.files, 0, seconds=TAKE_S, rate=RATE)
        self.base = root / "base"
        B.measure([sys.executable, "-m", "dag.cli", "init", str(self.base), "--no-simulator"], env=ENV, cwd=CODE[0])
        self.add(self.base, self.values, self.audio, "good", "--fps", "30", "--channel-names", str(self.names),
                 "--rig", "toy6", "--actor", "anna")
        self.take_bytes = TAKE_S * RATE * 4 + TAKE_S * 30 * len(NAMES) * 8  # the good take decoded: audio + matrix
        self.baseline: dict[str, int] = {}
        self.count = 0

    def fresh(self) -> Path:
        """A copy of the base workspace."""
        self.count += 1
        ws = self.root / f"ws{self.count}"
        shutil.copytree(self.base, ws, symlinks=True)
        return ws

    def add(self, ws: Path, solver: Path, audio: Path, take: str, *extra: str) -> dict:
        return B.measure(_a2f(ws, "add-take", "--solver", str(solver), "--audio", str(audio), "--subset", "ST1",
                              "--take", take, *extra), TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0])

    def measure_baselines(self) -> None:
        """Each command on the good take: its peak RSS is the bound's base."""
        runs = {
            "add-take": lambda ws: self.add(ws, self.values, self.audio, "good2", "--fps", "30"),
            "attach-solver": lambda ws: B.measure(_a2f(ws, "attach-solver", str(ws / "raw/ST1/good"), str(self.values),
                                                       "--fps", "30", "--replace"), TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0]),
            "run": lambda ws: B.measure(_a2f(ws, "run", "align@ST1/good"), TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0]),
            "status": lambda ws: B.measure(_a2f(ws, "status"), TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0]),
        }
        for kind, run in runs.items():
            result = run(self.fresh())
            if result["rc"] != 0:
                raise SystemExit(f"baseline {kind} failed: {result['lines'][-3:]}")
            self.baseline[kind] = result["peak_kb"]

    def raw_take(self, ws: Path, name: str, files: dict[str, Path], session: dict | None = None) -> Path:
        """A take placed in raw/ by hand: the good take's files, some replaced, session.json fields changed."""
        take = ws / "raw" / "ST1" / name
        shutil.copytree(ws / "raw" / "ST1" / "good", take)
        doc = json.loads((take / "session.json").read_text())
        doc["take_id"] = name
        for key, value in (session or {}).items():
            parent, _, leaf = key.rpartition(".")
            (doc[parent] if parent else doc)[leaf] = value
        (take / "session.json").write_text(json.dumps(doc, indent=2))
        for dest, src in files.items():
            (take / dest).unlink(missing_ok=True)
            shutil.move(str(src), take / dest)
        return take


def export_cases(b: Bench, tmp: Path) -> list[tuple[str, str, str, callable]]:
    """(case, reader, command kind, a function giving the command's result)."""
    audio = b.audio
    fps = ("--fps", "30")

    def add(solver, *extra):
        return lambda: b.add(b.fresh(), solver, audio, "bomb", *extra)

    cases = [
        ("npz_bzip2_3.8GB", "matrix .npz", "add-take",
         add(B.npz_bomb(tmp / "bomb.npz", 80_000_000, len(NAMES), NAMES, zipfile.ZIP_BZIP2), *fps)),
        ("npz_deflate_0.96GB", "matrix .npz", "add-take", add(B.npz_bomb(tmp / "bomb2.npz", 20_000_000, len(NAMES), NAMES), *fps)),
        ("npz_header_claims_0.7GB", "matrix .npz", "add-take", add(B.npz_lying(tmp / "lie.npz", 15_000_000, len(NAMES)), *fps)),
        ("npz_5000_members", "matrix .npz", "add-take", add(_many_members(tmp / "many.npz", 5000), *fps)),
        ("npy_header_claims_480GB", "matrix .npy", "add-take",
         add(B.npy_lying(tmp / "lie.npy", 10_000_000_000, len(NAMES)), *fps, "--channel-names", str(b.names))),
        ("npy_2M_frames_for_12s", "matrix .npy", "add-take",
         add(_npy(tmp / "long.npy", 2_000_000), *fps, "--channel-names", str(b.names))),
        ("faceshift_csv_2M_rows", "Faceshift CSV", "add-take",
         add(B.csv_long(tmp / "rows.csv", 2_000_000, NAMES), "--rig", "toy6")),
        ("matrix_csv_2M_rows", "matrix CSV", "add-take", add(B.matrix_csv_long(tmp / "mrows.csv", 2_000_000, NAMES), *fps)),
        ("faceshift_csv_7000_columns", "Faceshift CSV", "add-take", add(B.csv_wide(tmp / "wide.csv", 7000), "--rig", "toy6")),
        ("faceshift_csv_200MB_line", "Faceshift CSV", "add-take", add(_long_line(tmp / "line.csv", 200 << 20), "--rig", "toy6")),
    ]
    bomb = B.npz_bomb(tmp / "attach.npz", 20_000_000, len(NAMES), NAMES)
    cases.append(("attach_npz_deflate_0.96GB", "matrix .npz", "attach-solver", lambda: _attach(b, bomb)))
    return cases


def audio_cases(b: Bench, tmp: Path) -> list[tuple[str, str, str, callable]]:
    def add(audio):
        return lambda: b.add(b.fresh(), b.values, audio, "bomb", "--fps", "30")

    wav_lie = B.wav_lying(tmp / "lie.wav")
    truncated = tmp / "truncated.wav"
    truncated.write_bytes(B.wav_header(RATE, 1, TAKE_S * RATE * 2) + bytes(RATE * 2))  # says 12 s, holds 1 s
    channels = tmp / "channels.wav"
    channels.write_bytes(B.wav_header(RATE, 1000, 1000 * 2 * RATE) + bytes(1000 * 2 * 100))
    rate = tmp / "rate.wav"
    rate.write_bytes(B.wav_header(2_000_000, 1, 2 * 2_000_000 * TAKE_S) + bytes(2 * 2_000_000))
    flac = B.audio_long(tmp / "long.flac", 300, 8, 96000)  # the review's file: 300 s, 8 channels, 96 kHz
    return [
        ("flac_300s_8ch_96kHz", "audio", "add-take", add(flac)),
        ("flac_claims_2^36_frames", "audio", "add-take", add(B.flac_lying(tmp / "lie.flac"))),
        ("wav_header_claims_4GB", "audio", "add-take", add(wav_lie)),
        ("wav_truncated_12s_holds_1s", "audio", "add-take", add(truncated)),
        ("wav_header_1000_channels", "audio", "add-take", add(channels)),
        ("wav_header_2MHz", "audio", "add-take", add(rate)),
        ("run_flac_300s_8ch_96kHz", "audio", "run", lambda: _run_take(b, {"audio.flac": _copy(flac, tmp)},
                                                                       {"audio.file": "audio.flac"})),
    ]


def record_cases(b: Bench, tmp: Path) -> list[tuple[str, str, str, callable]]:
    bomb = B.yaml_alias_bomb()

    def yaml_case(name: str, text_of, command: tuple[str, ...], dvc: bool = False):
        def run():
            ws = b.fresh()
            if dvc:
                (ws / "pipelines.yaml").unlink()
                (ws / ".dvc").mkdir()
                (ws / "dvc.yaml").write_text(_dvc_bomb())
            else:
                path = ws / name
                path.write_text(text_of(path.read_text() if path.is_file() else ""))
            return B.measure(_a2f(ws, *(command(ws) if callable(command) else command)), TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0])
        return run

    with_bomb = lambda text: text + "\n" + bomb  # noqa: E731
    npz = B.npz_bomb(tmp / "run.npz", 20_000_000, len(NAMES), NAMES)
    big = tmp / "session.json"
    big.write_text(json.dumps({"schema_version": 3, "take_id": "big", "script": "x" * (200 << 20)}))
    return [
        ("params_yaml_alias_bomb_status", "params.yaml", "status", yaml_case("params.yaml", with_bomb, ("status",))),
        ("params_yaml_alias_bomb_run", "params.yaml", "run", yaml_case("params.yaml", with_bomb, ("run",))),
        ("catalog_yaml_alias_bomb_add_take", "catalog.yaml", "add-take",
         yaml_case("catalog.yaml", lambda _: bomb, ("add-take", "--solver", str(b.values), "--audio", str(b.audio),
                                                    "--subset", "ST1", "--take", "t2", "--fps", "30"))),
        ("catalog_yaml_alias_bomb_attach", "catalog.yaml", "attach-solver",
         yaml_case("catalog.yaml", lambda _: bomb, lambda ws: ("attach-solver", str(ws / "raw/ST1/good"), str(b.values), "--fps", "30", "--replace"))),
        ("pipelines_yaml_alias_bomb_status", "pipelines.yaml", "status",
         yaml_case("pipelines.yaml", with_bomb, ("status",))),
        ("pipelines_yaml_nested_100k_status", "pipelines.yaml", "status",
         yaml_case("pipelines.yaml", lambda t: t + "\ndeep: " + "[" * 100_000 + "]" * 100_000 + "\n", ("status",))),
        ("params_yaml_80MB_status", "params.yaml", "status",
         yaml_case("params.yaml", lambda t: t + "\nfiller: '" + "x" * (80 << 20) + "'\n", ("status",))),
        ("dvc_yaml_alias_bomb_status", "dvc.yaml", "status", yaml_case("dvc.yaml", None, ("status",), dvc=True)),
        ("session_json_200MB_run", "session.json", "run", lambda: _run_take(b, {"session.json": big}, None)),
        ("run_npz_deflate_0.96GB", "matrix .npz", "run",
         lambda: _run_take(b, {"solver.npz": _copy(npz, tmp)}, {"solver": "solver.npz"})),
        ("pipelines_lock_alias_bomb_status", "pipelines.lock", "status", yaml_case("pipelines.lock", lambda _: bomb, ("status",))),
        ("rig_json_200MB_run", "rig.json", "run", lambda: _run_take(b, {"rig.json": _big_json(tmp / "rig.json")}, None)),
        ("audio_clock_csv_300MB_run", "audio_clock.csv", "run",
         lambda: _run_take(b, {"audio_clock.csv": _clock(tmp / "audio_clock.csv", 300 << 20)}, None)),
        ("names_npy_header_claims_run", "solver_names.npy", "run",
         lambda: _run_take(b, {"solver_names.npy": _names_lie(tmp / "names_lie.npy")}, None)),
        ("names_txt_300MB_add_take", "channel names", "add-take",
         lambda: b.add(b.fresh(), b.values, b.audio, "bomb", "--fps", "30", "--rig", "toy6", "--channel-names",
                       str(_names_txt(tmp / "names.txt", 300 << 20)))),
        ("names_npy_header_claims_add_take", "channel names", "add-take",
         lambda: b.add(b.fresh(), b.values, b.audio, "bomb", "--fps", "30", "--rig", "toy6", "--channel-names",
                       str(_names_lie(tmp / "names_lie2.npy")))),
    ]


def _big_json(path: Path) -> Path:
    path.write_text(json.dumps({"name": "toy6", "channels": NAMES, "filler": "x" * (200 << 20)}))
    return path


def _clock(path: Path, size: int) -> Path:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("sample,host_time\n")
        block = "".join(f"{i * 1024},{i * 0.064:.6f}\n" for i in range(50_000))
        while fh.tell() < size:
            fh.write(block)
    return path


def _names_lie(path: Path) -> Path:
    path.write_bytes(B.npy_header((10_000_000_000,), "<U64"))  # claims 2.56 TB of names, holds none
    return path


def _names_txt(path: Path, size: int) -> Path:
    with open(path, "w", encoding="utf-8") as fh:
        line = "x" * 1023 + "\n"
        for _ in range(size // (1 << 20)):
            fh.write(line * 1024)
    return path


def _dvc_bomb() -> str:
    lines = ["stages:", "  s:", "    cmd: echo hi", "    meta:", "      a0: &a0 [lol]"]
    for i in range(1, 10):
        lines.append(f"      a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def _copy(src: Path, tmp: Path) -> Path:
    dest = Path(tempfile.mkdtemp(dir=tmp)) / src.name
    shutil.copyfile(src, dest)
    return dest


def _run_take(b: Bench, files: dict[str, Path], session: dict | None) -> dict:
    ws = b.fresh()
    b.raw_take(ws, "bomb", files, session)
    return B.measure(_a2f(ws, "run", "align@ST1/bomb"), TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0])


def _attach(b: Bench, export: Path) -> dict:
    ws = b.fresh()
    return B.measure(_a2f(ws, "attach-solver", str(ws / "raw/ST1/good"), str(export), "--fps", "30", "--replace"),
                     TIME_LIMIT_S, ADDRESS_SPACE, ENV, CODE[0])


def _npy(path: Path, frames: int) -> Path:
    np.save(path, np.zeros((frames, len(NAMES))))
    return path


def _many_members(path: Path, members: int) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for i in range(members):
            z.writestr(f"a{i}.npy", B.npy_header((1,)) + bytes(8))
    return path


def _long_line(path: Path, size: int) -> Path:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(["timestamp", "frame", "tracking", *NAMES]) + "\n0.0,0,1,0,0,0,0,0,")
        chunk = "1" * (1 << 20)
        for _ in range(size >> 20):
            fh.write(chunk)
        fh.write("\n")
    return path


def verdict(b: Bench, name: str, reader: str, kind: str, result: dict) -> dict:
    """One case's row: refused in one line, no traceback, in time, peak under its bound."""
    bound_kb = b.baseline[kind] + 4 * b.take_bytes // 1024 + SLACK_MB * 1024
    lines = [ln for ln in result["lines"] if ln.strip()]
    last = lines[-1] if lines else ""
    one_line = not result["traceback"] and (len(lines) == 1 if kind in ("add-take", "attach-solver", "status")
                                           else last.startswith("a2f: error:"))
    row = {"case": name, "reader": reader, "command": kind, "rc": result["rc"], "seconds": round(result["seconds"], 2),
           "peak_mb": round(result["peak_kb"] / 1024, 1), "bound_mb": round(bound_kb / 1024, 1),
           "refused": result["rc"] not in (0, "timeout"), "one_line": one_line, "traceback": result["traceback"],
           "message": last[:300]}
    row["ok"] = (row["refused"] and one_line and result["seconds"] <= TIME_LIMIT_S and result["peak_kb"] <= bound_kb)
    return row


def _commit(code: Path) -> str:
    import subprocess

    proc = subprocess.run(["git", "-C", str(code), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "-C", str(code), "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                           text=True).stdout.strip()
    return proc.stdout.strip() + (" (with uncommitted changes)" if dirty else "")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "bench" / "results" / "bombs.json"))
    ap.add_argument("--only", default="", help="comma-separated substrings of case names")
    ap.add_argument("--code", default=str(REPO), help="the checkout whose a2f runs the commands (e.g. an older one)")
    args = ap.parse_args()
    CODE[0] = Path(args.code).resolve()
    ENV["PYTHONPATH"] = str(CODE[0])
    with tempfile.TemporaryDirectory(prefix="a2f-bombs-") as tmp:
        root = Path(tmp)
        (root / "gen").mkdir()
        b = Bench(root)
        b.measure_baselines()
        t0 = time.monotonic()
        cases = export_cases(b, root / "gen") + audio_cases(b, root / "gen") + record_cases(b, root / "gen")
        made_s = time.monotonic() - t0
        rows = []
        for name, reader, kind, run in cases:
            if args.only and not any(k in name for k in args.only.split(",")):
                continue
            row = verdict(b, name, reader, kind, run())
            rows.append(row)
            print(f"{'ok ' if row['ok'] else 'BAD'} {name:<34} {kind:<13} rc={row['rc']!s:<3} {row['seconds']:>6.2f} s "
                  f"{row['peak_mb']:>7.1f} MB (bound {row['bound_mb']:.0f})  {row['message'][:110]}", file=sys.stderr)
        files = {p.name: p.stat().st_size for p in (root / "gen").rglob("*") if p.is_file()}
    summary = {"code": _commit(Path(args.code)), "cases": len(rows), "ok": sum(r["ok"] for r in rows), "tracebacks": sum(r["traceback"] for r in rows),
               "max_peak_mb": max(r["peak_mb"] for r in rows), "max_seconds": max(r["seconds"] for r in rows),
               "baseline_peak_mb": {k: round(v / 1024, 1) for k, v in b.baseline.items()},
               "take_decoded_mb": round(b.take_bytes / 2**20, 2), "slack_mb": SLACK_MB, "time_limit_s": TIME_LIMIT_S,
               "bomb_files_bytes": files, "making_bombs_s": round(made_s, 1)}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"summary": summary, "cases": rows}, indent=1) + "\n", encoding="utf-8")
    print(f"{summary['cases']} cases, {summary['ok']} ok; max RSS {summary['max_peak_mb']} MB, max time "
          f"{summary['max_seconds']} s, tracebacks={summary['tracebacks']} -> {out}")
    return 0 if summary["ok"] == summary["cases"] else 1


if __name__ == "__main__":
    sys.exit(main())
