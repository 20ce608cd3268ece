"""The matrix export family as a DCC script writes it: channel names plus a frames x channels array (.npy pair or .npz)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from capture.rigs import Rig, RigError, read_names

from .names import ImportError_

MATRIX_SUFFIXES = (".npy", ".npz")


def _load(path: Path, max_bytes: int):
    size = path.stat().st_size
    if size == 0:
        raise ImportError_(f"{path}: empty file")
    if size > max_bytes:
        raise ImportError_(f"{path}: {size / 1e9:.1f} GB is more than import.max_bytes ({max_bytes / 1e9:.1f} GB)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns about headers written by Python 2
            return np.load(path, allow_pickle=False)
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "pickle" in str(exc).lower():
            raise ImportError_(f"{path}: holds a pickled or object array; only plain numeric arrays are read") from None
        raise ImportError_(f"{path}: not a readable {path.suffix} file ({str(exc).splitlines()[0][:80]})") from None
    except Exception as exc:  # noqa: BLE001 - numpy raises many kinds for damaged files
        raise ImportError_(f"{path}: not a readable {path.suffix} file ({type(exc).__name__})") from None


def _npz_parts(path: Path, z) -> tuple[list[str] | None, np.ndarray]:
    arrays = {}
    for key in z.files:
        try:
            arrays[key] = z[key]
        except ValueError as exc:
            if "pickle" in str(exc).lower():
                raise ImportError_(f"{path}: array '{key}' is pickled or an object array; only plain arrays are read") from None
            raise ImportError_(f"{path}: array '{key}' is not readable ({str(exc).splitlines()[0][:80]})") from None
        except Exception as exc:  # noqa: BLE001 - zipfile and zlib raise many kinds for damaged archives
            raise ImportError_(f"{path}: array '{key}' is damaged ({type(exc).__name__}: {str(exc)[:80]})") from None
    names = arrays.get("names")
    values = arrays.get("values")
    if names is None:
        found = [a for a in arrays.values() if a.ndim == 1 and a.dtype.kind in "US"]
        names = found[0] if len(found) == 1 else None
    if values is None:
        found = [a for a in arrays.values() if a.ndim == 2]
        if len(found) != 1:
            raise ImportError_(f"{path}: expected one 2-D array (or one named 'values'), found {len(found)}")
        values = found[0]
    if names is not None and (names.ndim != 1 or names.dtype.kind not in "US"):
        raise ImportError_(f"{path}: array 'names' must be a 1-D array of strings, got {names.dtype} {names.shape}")
    return (None if names is None else [str(n) for n in names.tolist()]), values


def read_matrix(path: Path, names_path: Path | None, rig: Rig, max_bytes: int = 1 << 30) -> tuple[list[str], np.ndarray]:
    """Channel names and the (frames, channels) float64 matrix; ImportError_ names the file and what is wrong."""
    loaded = _load(path, max_bytes)
    if path.suffix.lower() == ".npz":
        with loaded as z:
            names, values = _npz_parts(path, z)
    else:
        names, values = None, loaded
    if names_path is not None:
        try:
            names = read_names(names_path)
        except RigError as exc:
            raise ImportError_(str(exc)) from None
    if values.dtype.kind not in "fiub":
        raise ImportError_(f"{path}: values are {values.dtype}, expected numbers")
    if values.ndim != 2:
        raise ImportError_(f"{path}: expected a frames x channels matrix, got shape {values.shape}")
    if values.shape[0] == 0:
        raise ImportError_(f"{path}: no frames")
    if names is None:
        names = list(rig.channels)
        if values.shape[1] != rig.width:
            raise ImportError_(f"{path}: {values.shape[1]} columns, but rig {rig.name} has {rig.width} channels (give the names file)")
    if len(names) != values.shape[1]:
        where = names_path or path
        raise ImportError_(f"{where}: {len(names)} names for the {values.shape[1]} columns of {path.name}")
    return names, values.astype(np.float64)
