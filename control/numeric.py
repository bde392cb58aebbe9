"""Scalar helpers for the 500 Hz control path: numpy's ufunc wrappers cost microseconds on a Python float."""

from __future__ import annotations

import numpy as np


def clamp(x: float, lo: float, hi: float) -> float:
    """``np.clip`` for one number, with the same result (NaN stays NaN)."""
    return min(max(x, lo), hi)


def cross3(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products in the same order (np.cross costs ~20 us on this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def index_or_slice(idx: np.ndarray):
    """``idx`` as the slice it spans when it is a contiguous ascending run (a slice indexes faster), else itself.
    Reading through a slice gives a view where the index array gives a copy: copy what is kept."""
    idx = np.asarray(idx)
    if idx.ndim == 1 and idx.size > 0 and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx
