"""Swing-foot trajectory: minimum-jerk horizontal motion and a half-sine lift, re-aimable
while in flight (the target moves with step adjustment)."""

from __future__ import annotations

import numpy as np


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] and its derivative d/ds."""
    s = float(np.clip(s, 0.0, 1.0))
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def swing_point(p_liftoff: np.ndarray, p_target: np.ndarray, yaw0: float, yaw1: float, t_s: float,
                duration_s: float, height_m: float, floor_z: float) -> tuple[np.ndarray, float, np.ndarray]:
    """Desired sole centre (3,) and yaw at ``t_s`` of a swing, and its velocity (3,) [m/s].

    Horizontal: minimum-jerk from lift-off to target; vertical: ``height_m`` sin(pi t / T)
    above the floor, so the sole leaves and lands with zero vertical position error.
    """
    s = t_s / duration_s
    b, db = min_jerk(s)
    xy = (1 - b) * np.asarray(p_liftoff[:2]) + b * np.asarray(p_target[:2])
    vxy = (np.asarray(p_target[:2]) - np.asarray(p_liftoff[:2])) * db / duration_s
    sc = float(np.clip(s, 0.0, 1.0))
    z = floor_z + height_m * np.sin(np.pi * sc)
    vz = height_m * np.pi / duration_s * np.cos(np.pi * sc) if 0.0 < s < 1.0 else 0.0
    dyaw = np.arctan2(np.sin(yaw1 - yaw0), np.cos(yaw1 - yaw0))
    return np.array([xy[0], xy[1], z]), yaw0 + b * dyaw, np.array([vxy[0], vxy[1], vz])
