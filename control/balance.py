"""Standing balance at robot-like PD gains: DCM feedback through the feet's centre of pressure,
realised as contact-consistent gravity-compensation torques (Pinocchio).

Why this design: with torque motors and Unitree's example gains (ankles kp 40) the ankles are
softer than the body's gravitational stiffness (m g h is about 220 N m/rad for the G1), so
joint PD alone lets the robot topple. The linear inverted pendulum gives the capture point
(DCM) xi = c + c_dot / omega, omega = sqrt(g / h); choosing the centre of pressure

    p = xi + k_dcm (xi - xi_ref)            (clipped to the support polygon)

makes xi converge to xi_ref at rate k_dcm * omega. The wanted ground wrench (vertical force
m g, horizontal force m omega^2 (c - p), centre of pressure p) is split between the two
soles, and the joint torques that transmit it while holding gravity are

    tau = g_a(q) - sum_i J_i,a(q)^T w_i,

sent as LowCmd feed-forward torques beside the joint PD that tracks the reference posture.
When the reference carries joint accelerations, g_a(q) becomes the inverse dynamics
(M(q) a + h(q, v))_a of that acceleration, so moving arms do not lag their PD.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from models.config import NonNegative
from models.g1 import constants as C
from models.g1.joint_table import JointTable

from .estimation import BaseEstimate
from .kinematics import SOLE_FRAMES

GRAVITY = 9.81


@dataclass
class BalanceConfig:
    """Tunable through ``--set balance.<field>=value``."""

    k_dcm: NonNegative = 1.5  # DCM convergence, in units of omega
    support_margin_m: NonNegative = 0.015  # keep the commanded CoP this far inside the soles
    feedforward: bool = True  # gravity compensation + CoP torques; off = joint PD only
    kp_scale: NonNegative = 1.0  # multiplies the default motor kp
    kd_scale: NonNegative = 1.0


@dataclass
class BalanceOutput:
    """Per-motor command (motor order, (29,) each) and diagnostics."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    cop_world: np.ndarray  # (2,) commanded centre of pressure [m]
    dcm_world: np.ndarray  # (2,) measured capture point [m]

    def fill(self, cmd, motor_slots: np.ndarray) -> None:
        """Write the per-motor targets, torques and gains into a LowCmd's motor slots."""
        mc = cmd.motor_cmd
        mc.q[motor_slots], mc.dq[motor_slots], mc.tau[motor_slots] = self.q, self.dq, self.tau
        mc.kp[motor_slots], mc.kd[motor_slots] = self.kp, self.kd


def contact_torques(model: pin.Model, data, q: np.ndarray, v: np.ndarray, joint_cols: np.ndarray,
                    contacts, ddq_ref: np.ndarray | None = None) -> np.ndarray:
    """Joint torques that hold the robot's dynamics while the soles carry the given forces.

    ``contacts``: (sole frame id, force (3,) world [N], centre of pressure (2,) world [m]).
    ``data`` must hold forward kinematics and joint Jacobians at ``q``. Returns (n_joints,)
    torques in the order of ``joint_cols``: tau = (M a + h)_a - sum_i J_i,a^T w_i, with
    w_i the force at the CoP expressed at the sole frame (LOCAL_WORLD_ALIGNED).
    """
    if ddq_ref is None:
        g = pin.computeGeneralizedGravity(model, data, q)
    else:
        a = np.zeros(model.nv)
        a[joint_cols] = ddq_ref
        g = pin.rnea(model, data, q, v, a)
    jt_w = np.zeros(model.nv)
    for f, force, cop in contacts:
        o = data.oMf[f].translation
        rx, ry = cop[0] - o[0], cop[1] - o[1]  # the CoP from the sole frame, in the ground plane
        fx, fy, fz = force
        wrench = np.array([fx, fy, fz, ry * fz, -rx * fz, rx * fy - ry * fx])  # (force, r x force)
        jt_w += pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED).T @ wrench  # (nv,)
    return (g - jt_w)[joint_cols]


class StandingBalance:
    def __init__(self, model: pin.Model, table: JointTable, config: BalanceConfig | None = None):
        self.cfg = config or BalanceConfig()
        self.model = model
        self.data = model.createData()
        self.table = table
        self.mass = float(pin.computeTotalMass(model))
        self._soles = [model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")]
        self._va = table.pin_v  # joint columns, motor order
        self.kp = np.array(C.default_kp()) * self.cfg.kp_scale
        self.kd = np.array(C.default_kd()) * self.cfg.kd_scale

    def compute(self, est: BaseEstimate, q_ref: np.ndarray, dq_ref: np.ndarray,
                com_ref_world: np.ndarray, ddq_ref: np.ndarray | None = None) -> BalanceOutput:
        """One control tick. ``q_ref``/``dq_ref``/``ddq_ref``: (29,) motor order [rad, rad/s,
        rad/s^2]; ``com_ref_world``: (3,) [m]. With ``ddq_ref`` the feed-forward holds the
        inverse dynamics of the reference joint acceleration (base acceleration taken as 0)."""
        m, d, cfg = self.model, self.data, self.cfg
        q, v = est.q, est.v
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        pin.centerOfMass(m, d, q, v)
        c, c_dot = d.com[0], d.vcom[0]
        sole_p = [d.oMf[f].translation for f in self._soles]
        sole_R = [d.oMf[f].rotation for f in self._soles]
        h = max(c[2] - 0.5 * (sole_p[0][2] + sole_p[1][2]), 0.3)
        omega = np.sqrt(GRAVITY / h)
        xi = c[:2] + c_dot[:2] / omega
        cop = xi + cfg.k_dcm * (xi - com_ref_world[:2])
        tau = np.zeros(C.NUM_MOTORS)
        cop_c, alpha, frame = self._clip_to_support(cop, sole_p, sole_R)
        if cfg.feedforward:
            f_xy = self.mass * omega**2 * (c[:2] - cop_c)
            origin, R_f = frame
            contacts = []
            for i, f in enumerate(self._soles):
                force = alpha[i] * np.array([f_xy[0], f_xy[1], self.mass * GRAVITY])
                # this sole's own CoP: the commanded x (feet frame), its own centre line in y
                local = R_f.T @ (sole_p[i][:2] - origin)
                p_i = origin + R_f @ np.array([(R_f.T @ (cop_c - origin))[0], local[1]])
                contacts.append((f, force, p_i))
            tau = contact_torques(m, d, q, v, self._va, contacts, ddq_ref)
        return BalanceOutput(np.asarray(q_ref, float), np.asarray(dq_ref, float), tau, self.kp, self.kd,
                             cop_c, xi)

    def _clip_to_support(self, cop, sole_p, sole_R):
        """Clip the CoP to the soles' hull (feet side by side) and split the load.

        Works in the feet frame: origin midway between the sole centres, x along the mean
        heading. Returns (clipped cop (2,), load share per sole (2,), (origin, R_feet (2,2))).
        """
        origin = 0.5 * (sole_p[0][:2] + sole_p[1][:2])
        yaw = np.arctan2(sole_R[0][1, 0] + sole_R[1][1, 0], sole_R[0][0, 0] + sole_R[1][0, 0])
        R_f = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        y_l = (R_f.T @ (sole_p[0][:2] - origin))[1]
        y_r = (R_f.T @ (sole_p[1][:2] - origin))[1]
        half_x = 0.5 * (C.SOLE_X_RANGE_M[1] - C.SOLE_X_RANGE_M[0]) - self.cfg.support_margin_m
        half_y = C.SOLE_Y_HALF_M - self.cfg.support_margin_m
        local = R_f.T @ (cop - origin)
        local[0] = np.clip(local[0], -half_x, half_x)
        local[1] = np.clip(local[1], min(y_l, y_r) - half_y, max(y_l, y_r) + half_y)
        a_l = float(np.clip((local[1] - y_r) / (y_l - y_r), 0.0, 1.0)) if abs(y_l - y_r) > 1e-6 else 0.5
        return origin + R_f @ local, np.array([a_l, 1.0 - a_l]), (origin, R_f)
