"""Size bombs for every reader of outside input: small files whose headers or contents claim huge sizes.

Shared by tests/dataset/ingest/test_bombs.py (a few cases) and bench/bombs.py (the campaign). Every writer streams, so
making a bomb never needs the memory the bomb claims.
"""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path

import numpy as np
from numpy.lib import format as npy_format

_MB = 1 << 20


def npy_header(shape: tuple[int, ...], dtype: str = "<f8") -> bytes:
    """The bytes of a version 1.0 `.npy` header for `shape` and `dtype`."""
    import io

    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def npz_bomb(path: Path, frames: int, channels: int, names: list[str] | None = None,
             compression: int = zipfile.ZIP_DEFLATED) -> Path:
    """A `.npz` whose 'values' is `frames` x `channels` float64 zeros, truly there: deflated (fast, about 230:1)
    or, with ZIP_BZIP2, about 10^6:1 (slower to make: 7 s per GB)."""
    with zipfile.ZipFile(path, "w", compression=compression, compresslevel=1 if compression == zipfile.ZIP_DEFLATED else 9) as z:
        if names is not None:
            import io

            buf = io.BytesIO()
            np.save(buf, np.array(names))
            z.writestr("names.npy", buf.getvalue())
        with z.open("values.npy", "w", force_zip64=True) as fh:
            fh.write(npy_header((frames, channels)))
            left = frames * channels * 8
            zeros = bytes(4 * _MB)
            while left > 0:
                fh.write(zeros[: min(left, len(zeros))])
                left -= len(zeros)
    return path


def npy_lying(path: Path, frames: int, channels: int, real_frames: int = 10) -> Path:
    """A `.npy` whose header claims `frames` x `channels` float64 but whose file holds `real_frames`."""
    path.write_bytes(npy_header((frames, channels)) + bytes(real_frames * channels * 8))
    return path


def npz_lying(path: Path, frames: int, channels: int) -> Path:
    """A `.npz` whose member header claims `frames` x `channels` but holds one frame (a stored, not deflated, member)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as z:
        z.writestr("values.npy", npy_header((frames, channels)) + bytes(channels * 8))
    return path


def csv_wide(path: Path, columns: int, rows: int = 30, fill: str = "head_rx") -> Path:
    """A Faceshift-style CSV with `columns` extra columns (repeats of `fill`, a column the format knows)."""
    header = ["timestamp", "frame", "tracking", *([fill] * columns), "jawOpen"]
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(header) + "\n")
        cells = ",".join(["0"] * (columns + 1))
        for i in range(rows):
            fh.write(f"{i / 30:.6f},{i},1,{cells}\n")
    return path


def csv_long(path: Path, rows: int, channels: list[str]) -> Path:
    """A Faceshift-style CSV of `rows` short rows (1/30 s apart), written in blocks."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(["timestamp", "frame", "tracking", *channels]) + "\n")
        zeros = ",".join(["0"] * len(channels))
        block = 100_000
        for start in range(0, rows, block):
            fh.write("".join(f"{i / 30:.4f},{i},1,{zeros}\n" for i in range(start, min(rows, start + block))))
    return path


def matrix_csv_long(path: Path, rows: int, channels: list[str]) -> Path:
    """A matrix CSV (the rig's names as header, no time column) of `rows` rows of zeros."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(channels) + "\n")
        line = ",".join(["0"] * len(channels)) + "\n"
        for start in range(0, rows, 100_000):
            fh.write(line * min(100_000, rows - start))
    return path


def audio_long(path: Path, seconds: float, channels: int, rate: int, fmt: str = "FLAC") -> Path:
    """Silence (with a little noise so it is not trivially short) of `seconds` x `channels` at `rate`, streamed."""
    import soundfile as sf

    rng = np.random.default_rng(0)
    subtype = "PCM_16" if fmt in ("FLAC", "WAV") else None
    with sf.SoundFile(str(path), "w", samplerate=rate, channels=channels, format=fmt, subtype=subtype) as f:
        left = int(seconds * rate)
        block = max(1, (4 * _MB) // (4 * channels))
        noise = (rng.integers(-1, 2, (block, channels)) / 32768).astype(np.float32)
        while left > 0:
            n = min(left, block)
            f.write(noise[:n])
            left -= n
    return path


def wav_header(rate: int, channels: int, data_bytes: int, bits: int = 16) -> bytes:
    """A canonical 44-byte PCM WAV header (sizes as given: they may lie)."""
    block = channels * bits // 8
    riff = min(36 + data_bytes, 0xFFFFFFFF)
    return (b"RIFF" + struct.pack("<I", riff) + b"WAVEfmt " +
            struct.pack("<IHHIIHH", 16, 1, channels, rate, (rate * block) & 0xFFFFFFFF, block & 0xFFFF, bits) +
            b"data" + struct.pack("<I", min(data_bytes, 0xFFFFFFFF)))


def wav_lying(path: Path, rate: int = 16000, channels: int = 1, claim_bytes: int = 0xFFFFFFF0,
              real_frames: int = 1600) -> Path:
    """A WAV whose header claims `claim_bytes` of samples but which holds `real_frames`."""
    path.write_bytes(wav_header(rate, channels, claim_bytes) + bytes(real_frames * channels * 2))
    return path


def yaml_alias_bomb(depth: int = 9, width: int = 9, key: str = "meta") -> str:
    """The billion-laughs document: `depth` levels of `width` aliases each, under `key`, a few hundred bytes."""
    lines = ["a0: &a0 [lol]"]
    for i in range(1, depth + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    lines.append(f"{key}: *a{depth}")
    return "\n".join(lines) + "\n"


def flac_lying(path: Path, claim_frames: int = (1 << 36) - 1, channels: int = 8, rate: int = 96000) -> Path:
    """A FLAC of 0.1 s whose STREAMINFO claims `claim_frames` sample frames (36 bits), its MD5 cleared."""
    audio_long(path, 0.1, channels, rate, "FLAC")
    data = bytearray(path.read_bytes())
    assert data[:4] == b"fLaC" and data[4] & 0x7F == 0  # STREAMINFO first
    packed = int.from_bytes(data[18:26], "big")
    packed = (packed & ~((1 << 36) - 1)) | (claim_frames & ((1 << 36) - 1))
    data[18:26] = packed.to_bytes(8, "big")
    data[26:42] = bytes(16)
    path.write_bytes(bytes(data))
    return path


_WRAPPER = """
import json, resource, subprocess, sys, time
start = time.monotonic()
try:
    proc = subprocess.run(sys.argv[2:], capture_output=True, text=True, timeout=float(sys.argv[1]))
    rc, out, err = proc.returncode, proc.stdout, proc.stderr
except subprocess.TimeoutExpired as exc:
    rc, out, err = "timeout", str(exc.stdout or ""), str(exc.stderr or "")
seconds = time.monotonic() - start
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({"rc": rc, "stdout": out, "stderr": err, "seconds": seconds, "peak_kb": peak}))
"""


def measure(args: list[str], timeout: float = 120, address_space: int | None = None, env: dict | None = None,
            cwd: Path | None = None) -> dict:
    """Run `args` under a small wrapper process (its only child): exit code, output, seconds and peak RSS in kB.

    `address_space` caps the command's virtual memory (RLIMIT_AS), so a bomb that gets through fails fast
    instead of eating the machine. Run from `cwd` (`python -m` puts it first on the path)."""
    import json
    import resource
    import subprocess
    import sys

    def limit() -> None:
        if address_space is not None:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    proc = subprocess.run([sys.executable, "-c", _WRAPPER, str(timeout), *args], capture_output=True, text=True,
                          timeout=timeout + 30, env=env, preexec_fn=limit, cwd=cwd)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    text = (result["stdout"] + result["stderr"]).strip()
    result["lines"] = text.splitlines()
    result["traceback"] = "Traceback (most recent call last)" in text
    return result


def a2f_args(ws: Path, *args: str) -> list[str]:
    """The real CLI's command line for workspace `ws`."""
    import sys

    return [sys.executable, "-m", "dag.cli", "-C", str(ws), *args]
