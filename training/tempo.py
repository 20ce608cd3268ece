"""Tempo copies: a training take played faster or slower, as augmentation (the profile's `tempo`).

A copy `factor` times as long has its per-frame features and targets linearly interpolated in time. A column that
is a time derivative of order k (an MFCC delta: k = 1, a delta-delta: k = 2) is scaled by 1 / factor^k, as the
derivative of the slower or faster speech would be; coefficients (order 0) and FACEGOOD's LPC keep their values
(LPC rows are stretched as their 4 sub-frames). Mask and valid hold where both neighbouring frames that a copy frame
mixes hold. Pure math on arrays: the trainer decides which takes get copies (the takes it trains on; a take a
network is selected or scored on is never stretched). Not in the paper (Tian et al. 2019 train on
the recorded takes only); the gain it buys is measured in bench/motion.py.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from dag.errors import InputError, show
from dataset.shards.loader import TakeArrays

LOW, HIGH = 0.5, 2.0  # the factors a profile may ask for: beyond them speech stops sounding like the actor's
SPACING = 1e-3  # factors closer than this to 1 or to each other are one tempo


def factors(value: Any) -> tuple[float, ...] | None:
    """The profile's `tempo` as a sorted tuple of factors (None: no copies); InputError in one line when it is not a
    list of numbers between LOW and HIGH, at least SPACING from 1 and from each other."""
    if value is None or (isinstance(value, (list, tuple)) and not value):
        return None
    if not isinstance(value, (list, tuple)) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise InputError(f"params.yaml: tempo: expected a list of factors such as [0.9, 1.1], got {show(value)}")
    out = tuple(sorted(float(v) for v in value))
    bad = [v for v in out if not (math.isfinite(v) and LOW <= v <= HIGH) or abs(v - 1.0) < SPACING]
    if bad:
        raise InputError(f"params.yaml: tempo: {bad[0]!r} is not a factor between {LOW} and {HIGH} other than 1")
    if any(b - a < SPACING for a, b in zip(out, out[1:])):
        raise InputError(f"params.yaml: tempo: {show(value)} repeats a factor (factors {SPACING} apart at least)")
    return out


def derivative_orders(dim: int, n_coeffs: int | None, deltas: int) -> np.ndarray:
    """(dim,) order of each feature column: MFCC blocks of `n_coeffs` columns, coefficients then deltas up to
    `deltas` (n_coeffs None: no derivatives, e.g. LPC); InputError when the layout does not cover `dim`."""
    if n_coeffs is None:
        return np.zeros(dim, np.int64)
    if n_coeffs * (1 + deltas) != dim:
        raise InputError(f"tempo: {dim} feature columns are not {n_coeffs} MFCCs with {deltas} order(s) of deltas")
    return np.repeat(np.arange(1 + deltas), n_coeffs)


def _positions(n: int, m: int, factor: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For m points at k / factor on a sequence of n: the lower and upper neighbours and the upper's weight."""
    x = np.minimum(np.arange(m) / factor, n - 1)
    lo = np.minimum(x.astype(np.int64), n - 1)
    hi = np.minimum(lo + 1, n - 1)
    return lo, hi, x - lo


def _mix(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> np.ndarray:
    w = w.reshape(-1, *([1] * (a.ndim - 1)))
    return a[lo].astype(np.float64) * (1 - w) + a[hi].astype(np.float64) * w


def stretched(take: TakeArrays, factor: float, orders: np.ndarray, sub: int = 1) -> TakeArrays:
    """A copy of `take` (at least 2 frames) played `factor` times as long, named TAKE@FACTOR, its derivative columns
    rescaled; with `sub`, each feature row is `sub` sub-frames in time order (FACEGOOD's LPC: 4), stretched as such.
    The copy carries only what the network reads: `features`, no separate lpc column."""
    n = len(take.valid)
    m = int(math.floor((n - 1) * factor + 1e-9)) + 1  # frame k of the copy is frame k / factor of the take
    lo, hi, w = _positions(n, m, factor)
    hold = lambda a: a[lo] & (a[hi] | (w == 0).reshape(-1, *([1] * (a.ndim - 1))))  # noqa: E731
    dim = take.features.shape[1]
    rows = take.features.reshape(n * sub, dim // sub)  # sub-frames in time order
    slo, shi, sw = _positions(n * sub, m * sub, factor)
    scale = (1.0 / factor) ** orders.astype(np.float64).reshape(sub, dim // sub)[0]
    features = (_mix(rows, slo, shi, sw) * scale).reshape(m, dim).astype(take.features.dtype)
    return replace(take, take=f"{take.take}@{factor:g}", features=features,
                   targets=_mix(take.targets, lo, hi, w).astype(take.targets.dtype), mask=hold(take.mask),
                   valid=hold(take.valid), padded=None, lpc=None)


def copies(takes: Sequence[TakeArrays], tempi: Sequence[float], orders: np.ndarray, sub: int = 1) -> list[TakeArrays]:
    """Every take's copy at every factor, in take then factor order (takes of fewer than 2 frames have none)."""
    return [stretched(t, f, orders, sub) for t in takes if len(t.valid) >= 2 for f in tempi]
