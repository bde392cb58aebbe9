"""Linear inverted pendulum and divergent component of motion (DCM), in closed form.

With CoM c (horizontal, m), constant height h and omega = sqrt(g / h), the LIPM is
c_ddot = omega^2 (c - p) for centre of pressure p. Its DCM xi = c + c_dot / omega obeys
xi_dot = omega (xi - p): with p held constant,

    xi(t) = p + exp(omega t) (xi(0) - p),     c follows xi as c_dot = omega (xi - c).

The walking controller uses the same DCM for its balance feedback (the measured DCM error drives the
centre of pressure, and optionally the step adjustment); the CoM plan itself comes from LIPM
preview control (``preview``), which handles the footstep plan's ZMP reference directly.
"""

from __future__ import annotations

import numpy as np

from .gait import rot

GRAVITY = 9.81


def omega(com_height_m: float) -> float:
    """LIPM natural frequency [1/s]."""
    return float(np.sqrt(GRAVITY / com_height_m))


def dcm(com: np.ndarray, com_vel: np.ndarray, w: float) -> np.ndarray:
    """xi = c + c_dot / omega."""
    return np.asarray(com) + np.asarray(com_vel) / w


def dcm_after(xi0: np.ndarray, cop: np.ndarray, w: float, t_s: float) -> np.ndarray:
    """DCM after ``t_s`` with the CoP held at ``cop``."""
    cop = np.asarray(cop)
    return cop + np.exp(w * t_s) * (np.asarray(xi0) - cop)


def com_after(c0: np.ndarray, xi0: np.ndarray, cop: np.ndarray, w: float, t_s: float) -> np.ndarray:
    """CoM after ``t_s`` with the CoP held at ``cop`` (closed-form LIPM solution)."""
    c0, xi0, cop = map(np.asarray, (c0, xi0, cop))
    e = np.exp(w * t_s)
    # c(t) = p + (xi0 - p) e^{wt}/2 + (2 c0 - xi0 - p) e^{-wt}/2
    return cop + 0.5 * (xi0 - cop) * e + 0.5 * (2 * c0 - xi0 - cop) / e


def periodic_dcm_offset(step_xy_m: np.ndarray, step_width_m: float, next_is_left: bool, w: float,
                        t_step_s: float) -> np.ndarray:
    """Offset b = xi(touchdown) - p_next of a periodic gait, in the heading frame [m].

    A gait advancing ``step_xy_m`` (x forward, y left) per step, feet ``step_width_m`` apart,
    with the CoP held at each stance foot for ``t_step_s``:
        b_x = L_x / (E - 1),    b_y = L_y / (E - 1) -+ W / (E + 1),   E = exp(omega T).
    The sign of the width term points from the next foot toward the gait's centre line.
    """
    E = np.exp(w * t_step_s)
    bx = step_xy_m[0] / (E - 1.0)
    by = step_xy_m[1] / (E - 1.0) + (-1.0 if next_is_left else 1.0) * step_width_m / (E + 1.0)
    return np.array([bx, by])


def dcm_error(xi_meas_rel: np.ndarray, xi_ref_rel: np.ndarray, turn_rad: float = 0.0) -> np.ndarray:
    """Measured minus reference DCM, each relative to its stance sole, with the reference turned by ``turn_rad``
    (the stance sole's measured yaw minus its planned yaw; 0: compare in the plan's axes). A robot that is the
    reference turned rigidly about its stance sole then has no error."""
    return np.asarray(xi_meas_rel, float) - rot(turn_rad) @ np.asarray(xi_ref_rel, float)

