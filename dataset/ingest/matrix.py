"""The matrix export family as a DCC script writes it: channel names plus a frames x channels array (.npy pair or .npz).

Nothing is decoded before its header is checked: each array's shape and dtype come from its `.npy` header
(read with numpy.lib.format, for a `.npy` file and for every `.npz` member), its decoded size (as float64)
must fit `max_bytes`, its frame count pass `check_frames` (the audio's length), and exactly the bytes the
header promises are read.
"""

from __future__ import annotations

import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Callable

import numpy as np
from numpy.lib import format as npy_format

from capture.rigs import Rig, RigError, read_names

from dataset.ingest.names import ImportError_

MATRIX_SUFFIXES = (".npy", ".npz")
MAX_MEMBERS = 16  # arrays in one .npz export (it needs two: names and values)
FrameCheck = Callable[[int], None]  # raises ImportError_ for a frame count the take's audio cannot match
ShapeCheck = Callable[[tuple[int, ...], int | None], None]  # a matrix's shape and its .npz's own names count


@dataclass(frozen=True)
class Header:
    """What a `.npy` header promises: shape, dtype and element order."""

    shape: tuple[int, ...]
    dtype: np.dtype
    fortran: bool

    @property
    def nbytes(self) -> int:
        """Bytes of data the header promises."""
        return int(np.prod(self.shape, dtype=object)) * self.dtype.itemsize


def _header(fh: BinaryIO, where: str) -> Header:
    """The `.npy` header at `fh`'s position; ImportError_ for a damaged or pickled one."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns about headers written by Python 2
            version = npy_format.read_magic(fh)
            reader = npy_format.read_array_header_1_0 if version == (1, 0) else npy_format.read_array_header_2_0
            shape, fortran, dtype = reader(fh)
    except Exception as exc:  # noqa: BLE001 - numpy raises many kinds for damaged headers
        raise ImportError_(f"{where}: not a readable .npy header ({str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__})") from None
    if dtype.hasobject:
        raise ImportError_(f"{where}: holds a pickled or object array; only plain numeric arrays are read")
    return Header(tuple(int(n) for n in shape), dtype, bool(fortran))


def _check_size(head: Header, where: str, max_bytes: int, check_frames: FrameCheck | None) -> None:
    """ImportError_ when the array, decoded as float64, is over `max_bytes`; `check_frames` sees a matrix's frames."""
    cells = int(np.prod(head.shape, dtype=object))
    decoded = cells * max(8, head.dtype.itemsize)
    if decoded > max_bytes:
        raise ImportError_(f"{where}: its header declares {head.shape} {head.dtype}, {decoded / 1e9:.2f} GB decoded, "
                           f"more than import.max_bytes ({max_bytes / 1e9:.2f} GB)")
    if check_frames is not None and len(head.shape) == 2:
        check_frames(head.shape[0])


def _data(fh: BinaryIO, head: Header, where: str) -> np.ndarray:
    """Exactly the bytes `head` promises, as its array; ImportError_ when fewer are there."""
    try:
        raw = fh.read(head.nbytes)
    except Exception as exc:  # noqa: BLE001 - zipfile and zlib raise many kinds for damaged archives
        raise ImportError_(f"{where}: damaged ({type(exc).__name__}: {str(exc)[:80]})") from None
    if len(raw) != head.nbytes:
        raise ImportError_(f"{where}: truncated: its header declares {head.nbytes} bytes of data, the file holds {len(raw)}")
    return np.frombuffer(raw, dtype=head.dtype).reshape(head.shape, order="F" if head.fortran else "C")


def _open(path: Path, max_bytes: int) -> None:
    """ImportError_ for an empty file or one over `max_bytes`."""
    size = path.stat().st_size
    if size == 0:
        raise ImportError_(f"{path}: empty file")
    if size > max_bytes:
        raise ImportError_(f"{path}: {size / 1e9:.1f} GB is more than import.max_bytes ({max_bytes / 1e9:.1f} GB)")


def _npy(path: Path, max_bytes: int, check_frames: FrameCheck | None, check_shape: ShapeCheck) -> np.ndarray:
    """The array of a `.npy` file, its header checked first."""
    with open(path, "rb") as fh:
        head = _header(fh, str(path))
        _check_values(path, head)
        check_shape(head.shape, None)
        _check_size(head, str(path), max_bytes, check_frames)
        return _data(fh, head, str(path))


def _check_values(path: Path, head: Header) -> None:
    """ImportError_ unless the header promises a frames x channels matrix of numbers."""
    if head.dtype.kind not in "fiub":
        raise ImportError_(f"{path}: values are {head.dtype}, expected numbers")
    if len(head.shape) != 2:
        raise ImportError_(f"{path}: expected a frames x channels matrix, got shape {head.shape}")


def _npz_headers(path: Path, z: zipfile.ZipFile, max_bytes: int) -> dict[str, tuple[zipfile.ZipInfo, Header]]:
    """Every member's header, the members' declared sizes summed against `max_bytes`."""
    members = [i for i in z.infolist() if not i.is_dir()]
    if len(members) > MAX_MEMBERS:
        raise ImportError_(f"{path}: {len(members)} arrays, more than {MAX_MEMBERS} (an export needs names and values)")
    declared = sum(i.file_size for i in members)
    if declared > max_bytes:
        raise ImportError_(f"{path}: its members declare {declared / 1e9:.2f} GB uncompressed, more than "
                           f"import.max_bytes ({max_bytes / 1e9:.2f} GB)")
    heads = {}
    for info in members:
        key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        where = f"{path}: array '{key}'"
        try:
            with z.open(info) as fh:
                head = _header(fh, where)
        except ImportError_:
            raise
        except Exception as exc:  # noqa: BLE001 - zipfile and zlib raise many kinds for damaged archives
            raise ImportError_(f"{where} is damaged ({type(exc).__name__}: {str(exc)[:80]})") from None
        _check_size(head, where, max_bytes, None)
        if head.nbytes > info.file_size:
            raise ImportError_(f"{where}: its header declares {head.nbytes} bytes of data, the member holds {info.file_size}")
        heads[key] = (info, head)
    return heads


def _member(path: Path, z: zipfile.ZipFile, key: str, info: zipfile.ZipInfo, head: Header) -> np.ndarray:
    """One member's data, read after its header was checked."""
    where = f"{path}: array '{key}'"
    try:
        with z.open(info) as fh:
            _header(fh, where)
            return _data(fh, head, where)
    except ImportError_:
        raise
    except Exception as exc:  # noqa: BLE001 - zipfile and zlib raise many kinds for damaged archives
        raise ImportError_(f"{where} is damaged ({type(exc).__name__}: {str(exc)[:80]})") from None


def _npz(path: Path, max_bytes: int, check_frames: FrameCheck | None,
         check_shape: ShapeCheck) -> tuple[list[str] | None, np.ndarray]:
    """Names (None when the archive has none) and values of a `.npz` export, every header checked first."""
    try:
        z = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ImportError_(f"{path}: not a readable .npz file ({type(exc).__name__}: {str(exc)[:80]})") from None
    with z:
        heads = _npz_headers(path, z, max_bytes)
        names_key = "names" if "names" in heads else _only(heads, lambda h: len(h.shape) == 1 and h.dtype.kind in "US")
        values_key = "values" if "values" in heads else _only(heads, lambda h: len(h.shape) == 2)
        if values_key is None:
            found = sum(len(h.shape) == 2 for _, h in heads.values())
            raise ImportError_(f"{path}: expected one 2-D array (or one named 'values'), found {found}")
        if names_key is not None:
            head = heads[names_key][1]
            if len(head.shape) != 1 or head.dtype.kind not in "US":
                raise ImportError_(f"{path}: array 'names' must be a 1-D array of strings, got {head.dtype} {head.shape}")
        head = heads[values_key][1]
        _check_values(path, head)
        check_shape(head.shape, None if names_key is None else heads[names_key][1].shape[0])
        _check_size(head, f"{path}: array '{values_key}'", max_bytes, check_frames)
        names = None if names_key is None else [str(n) for n in _member(path, z, names_key, *heads[names_key]).tolist()]
        return names, _member(path, z, values_key, *heads[values_key])


def _only(heads: dict[str, tuple[zipfile.ZipInfo, Header]], pick) -> str | None:
    found = [k for k, (_, h) in heads.items() if pick(h)]
    return found[0] if len(found) == 1 else None


def read_matrix(path: Path, names_path: Path | None, rig: Rig, max_bytes: int = 1 << 30,
                check_frames: FrameCheck | None = None) -> tuple[list[str], np.ndarray]:
    """Channel names and the (frames, channels) float64 matrix; ImportError_ names the file and what is wrong."""
    _open(path, max_bytes)
    given = None
    if names_path is not None:
        try:
            given = read_names(names_path)
        except RigError as exc:
            raise ImportError_(str(exc)) from None
    check = lambda shape, own: _check_columns(path, names_path, rig, shape, own if given is None else len(given))  # noqa: E731
    if path.suffix.lower() == ".npz":
        names, values = _npz(path, max_bytes, check_frames, check)
    else:
        names, values = None, _npy(path, max_bytes, check_frames, check)
    if values.shape[0] == 0:
        raise ImportError_(f"{path}: no frames")
    names = given if given is not None else names if names is not None else list(rig.channels)
    return names, values.astype(np.float64)


def _check_columns(path: Path, names_path: Path | None, rig: Rig, shape: tuple[int, ...], count: int | None) -> None:
    """ImportError_ unless the matrix has a column per name (`count` names, None: the rig's channels), saying when
    it looks transposed (channels x frames), before its frames are checked or its data read."""
    want = rig.width if count is None else count
    if shape[1] == want:
        return
    if shape[0] == want:
        raise ImportError_(f"{path}: shape {shape[0]} x {shape[1]} looks transposed (channels x frames): its {shape[0]} "
                           f"rows match the {want} channels, its {shape[1]} columns do not; save it as frames x channels")
    if count is None:
        raise ImportError_(f"{path}: {shape[1]} columns, but rig {rig.name} has {rig.width} channels (give the names file)")
    raise ImportError_(f"{names_path or path}: {count} names for the {shape[1]} columns of {path.name}")
