"""Scalar helpers for the 500 Hz control path: numpy's ufunc wrappers cost microseconds on a Python float."""

from __future__ import annotations

import numpy as np


def clamp(x: float, lo: float, hi: float) -> float:
    """``np.clip`` for one number, with the same result (NaN stays NaN)."""
    return min(max(x, lo), hi)


def cross3(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products in the same order (np.cross costs ~20 us on this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
