"""Linear inverted pendulum and divergent component of motion (DCM), in closed form.

With CoM c (horizontal, m), constant height h and omega = sqrt(g / h), the LIPM is
c_ddot = omega^2 (c - p) for centre of pressure p. Its DCM xi = c + c_dot / omega obeys
xi_dot = omega (xi - p): with p held constant,

    xi(t) = p + exp(omega t) (xi(0) - p),     c follows xi as c_dot = omega (xi - c).

The walker plans its CoM from the DCM of the footsteps' ZMP (``dcm_plan``) and feeds back on the measured DCM
error (``DcmTracker``, walker stage 4): it drives the centre of pressure (the ankle strategy) and the step
adjustment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import Positive

from . import gait as G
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


@dataclass
class DcmConfig:
    """``walking.dcm``: how the measured DCM is compared with the plan."""

    # in the stance sole's own frame (its measured yaw against the planned one), the planned CoP turned with it, so
    # a robot turned about its stance sole by slip has no DCM error from the turn alone
    sole_frame: bool = True
    error_filter_hz: Positive = 10.0  # low-pass on the DCM error used for stepping and capture (touchdown impacts)


class DcmTracker:
    """Walker stage 4: the DCM error relative to the support (``e_xi``), the stance sole's measured minus planned
    yaw (``turn``) and the low-passed error (``e_xi_filt``) the step adjustment and capture steps use."""

    def __init__(self, cfg: DcmConfig, dt_s: float):
        self.cfg, self.dt = cfg, dt_s
        self._a_e = 1.0 - np.exp(-2 * np.pi * cfg.error_filter_hz * dt_s)  # the error filter's gain
        self.reset()

    def reset(self) -> None:
        self.turn = 0.0
        self.e_xi = np.zeros(2)
        self.e_xi_filt = np.zeros(2)

    def update(self, ph: G.Phase, c_ref, cd_ref, c_meas, v_meas, w: float, estimator) -> None:
        off_ref, off_meas, anchor = estimator.support_point(ph)
        xi_ref = c_ref + cd_ref / w - off_ref
        xi_meas = c_meas[:2] + v_meas[:2] / w - off_meas
        turn = 0.0  # the stance sole's measured minus planned yaw
        if self.cfg.sole_frame and anchor is not None:
            turn = G.wrap(estimator.sole_pose(anchor)[1] - ph.feet[anchor][2])
        self.e_xi = dcm_error(xi_meas, xi_ref, turn)
        self.turn = turn
        self.off_ref, self.off_meas = off_ref, off_meas
        self.e_xi_filt += self._a_e * (self.e_xi - self.e_xi_filt)
