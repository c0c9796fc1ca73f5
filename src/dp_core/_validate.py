"""Argument checks shared by the core: shapes and finiteness, naming the argument."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from .errors import InputError


def as3(values: Iterable[float]) -> tuple[float, float, float]:
    """Exactly three values (surge, sway, yaw) as a fixed-length tuple; ValueError for any other count."""
    a, b, c = values
    return a, b, c


def vector(name: str, value, size: int) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` or raise InputError."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric vector of length {size}: {exc}") from None
    if arr.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def finite3(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    """Fast path for the per-step calls: three finite floats as a tuple."""
    try:
        a, b, c = value
        a = float(a)
        b = float(b)
        c = float(c)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three numbers (X, Y, N), got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise InputError(f"{name} must be finite, got {[a, b, c]}")
    return a, b, c


def matrix(name: str, value, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, optionally of a fixed shape."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric matrix: {exc}") from None
    if arr.ndim != 2 or (rows is not None and arr.shape[0] != rows) or (cols is not None and arr.shape[1] != cols):
        want = f"({rows if rows is not None else 'k'}, {cols if cols is not None else 'k'})"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite")
    return arr
