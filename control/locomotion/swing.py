"""Swing-foot trajectory: minimum-jerk horizontal motion and yaw, and a vertical bump
z = h 64 s^3 (1 - s)^3 (peak h at mid-swing, zero velocity and acceleration at lift-off and
touchdown, so the foot is set down rather than dropped)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import Fraction, Positive

from ..numeric import clamp


@dataclass
class SwingConfig:
    """``walking.swing``."""

    height_m: Positive = 0.06  # the bump's peak at mid-swing
    lift_frac: Fraction = 0.05  # fraction of the swing at each end with vertical motion only (lift-off, touchdown)


def min_jerk(s: float) -> tuple[float, float, float]:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1], and its first two derivatives d/ds."""
    s = float(clamp(s, 0.0, 1.0))
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3)


def bump(s: float) -> tuple[float, float, float]:
    """64 s^3 (1-s)^3 and its derivatives d/ds, d2/ds2 (0 outside [0, 1])."""
    if s <= 0.0 or s >= 1.0:
        return 0.0, 0.0, 0.0
    f = 64 * s**3 * (1 - s) ** 3
    df = 64 * (3 * s**2 * (1 - s) ** 3 - 3 * s**3 * (1 - s) ** 2)
    d2 = 64 * (6 * s * (1 - s) ** 3 - 18 * s**2 * (1 - s) ** 2 + 6 * s**3 * (1 - s))
    return f, df, d2


def swing_point(p0: np.ndarray, p1: np.ndarray, t_s: float, duration_s: float, height_m: float,
                floor_z: float = 0.0, lift_frac: float = 0.1):
    """Sole pose along a swing from pose ``p0`` to ``p1`` ((x, y, yaw) each) at ``t_s``.

    Returns (position (3,), yaw, velocity (3,), yaw rate, acceleration (3,)). The horizontal
    motion runs over the middle of the swing (after ``lift_frac`` and before 1 - lift_frac of
    it), so the sole leaves and lands vertically.
    """
    T = duration_s
    s = clamp(t_s / T, 0.0, 1.0)
    a, b = lift_frac, 1.0 - lift_frac
    sh = (s - a) / (b - a)
    m, dm, ddm = min_jerk(sh)
    if not 0.0 < sh < 1.0:
        dm = ddm = 0.0
    k = 1.0 / ((b - a) * T)  # d sh / dt
    d = np.asarray(p1, float) - np.asarray(p0, float)
    d[2] = np.arctan2(np.sin(d[2]), np.cos(d[2]))
    xyy = np.asarray(p0, float) + m * d
    vxyy = d * dm * k
    axyy = d * ddm * k * k
    z, dz, ddz = bump(float(s))
    pos = np.array([xyy[0], xyy[1], floor_z + height_m * z])
    vel = np.array([vxyy[0], vxyy[1], height_m * dz / T])
    acc = np.array([axyy[0], axyy[1], height_m * ddz / T / T])
    return pos, float(xyy[2]), vel, float(vxyy[2]), acc
