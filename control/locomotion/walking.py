"""Model-based walking controller for the torque-motor G1: DCM stepping, swing trajectories,
whole-body IK from the measured state, and contact-consistent inverse-dynamics torques.

Per control tick (LowState in, LowCmd out; no simulator ground truth):

1. leg odometry with the controller's own contact schedule -> base state, CoM, DCM xi;
2. gait phase: stand | shift (weight onto the first stance foot) | single support | double support;
3. footstep: the swing sole aims where the DCM will be at touchdown minus the periodic-gait
   offset for the commanded velocity (``dcm.periodic_dcm_offset``), clamped to the legs'
   reach; re-aimed every tick until ``adjust_until`` of the swing, which is what recovers
   pushes;
4. CoP: at the stance sole (single support), moving from the old to the new stance sole
   (double support), DCM feedback toward the feet's centre (standing);
5. whole-body IK (mink) for the joint targets, and tau = ID - J^T w for the feed-forward.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from g1_stack.robot.messages import MOTOR_MODE_ENABLED, LowCmd, LowState
from models.g1 import constants as C
from models.g1.joint_table import JointTable

from ..balance import GRAVITY, contact_torques
from ..estimation import LegOdometry
from ..ik.walking_ik import WalkingIK, WalkingIkConfig
from ..kinematics import SOLE_FRAMES, pin_to_mj_qpos
from . import dcm
from .swing import swing_point

OTHER = {"left": "right", "right": "left"}


@dataclass
class WalkingConfig:
    """Gait and gains; every field tunable with ``--set walking.<field>=...``."""

    step_time_s: float = 0.35  # single support
    double_support_s: float = 0.1
    shift_time_s: float = 0.4  # standing -> first lift-off
    step_width_m: float = 0.22  # nominal lateral distance between the soles
    step_height_m: float = 0.06
    pelvis_height_m: float = 0.76
    pelvis_height_rate_m_s: float = 0.05  # the reference height moves at most this fast
    max_step_forward_m: float = 0.35
    max_step_backward_m: float = 0.2
    min_width_m: float = 0.17
    max_width_m: float = 0.40
    max_step_yaw_rad: float = 0.35
    adjust_until: float = 0.8  # fraction of the swing after which its target freezes
    swing_lead_s: float = 0.0  # the swing PD chases the trajectory this far ahead (its lag at these gains)
    landing_depth_m: float = 0.01  # the swing trajectory ends this far below the floor: a firm landing
    k_dcm_stand: float = 1.5
    stop_speed_m_s: float = 0.02  # commands below this (and |wz| below 0.05) mean stop
    kp_scale: float = 1.0
    kd_scale: float = 1.0
    ik: WalkingIkConfig = field(default_factory=WalkingIkConfig)


@dataclass
class GaitState:
    phase: str = "stand"  # stand | shift | single | double
    t_phase_s: float = 0.0
    stance: str = "left"  # stance sole in single support (the new one in double support)
    liftoff_xy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    liftoff_yaw: float = 0.0
    target_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    target_yaw: float = 0.0
    heading: float = 0.0  # commanded heading [rad]
    pelvis_z: float = 0.0  # pelvis height reference, ramped toward the configured height [m]
    steps: int = 0


def _rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _yaw(R: np.ndarray) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


class WalkingController:
    def __init__(self, pin_model: pin.Model, table: JointTable, ik_model, control_dt_s: float,
                 cfg: WalkingConfig | None = None):
        self.cfg = cfg = cfg or WalkingConfig()
        self.m = pin_model
        self.d = pin_model.createData()
        self.table = table
        self.dt = control_dt_s
        self.odometry = LegOdometry(pin_model, table)
        self.ik = WalkingIK(ik_model, cfg.ik)
        self.ik_model = ik_model
        self.mass = float(pin.computeTotalMass(pin_model))
        self.sole = {s: pin_model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")}
        self._leg_motors = {"left": np.arange(0, 6), "right": np.arange(6, 12)}
        self.kp = np.array(C.default_kp()) * cfg.kp_scale
        self.kd = np.array(C.default_kd()) * cfg.kd_scale
        self.cmd = LowCmd(mode_pr=C.MODE_PR_PITCH_ROLL, mode_machine=C.MODE_MACHINE_G1_29DOF)
        self.cmd.motor_cmd.mode[table.motor] = MOTOR_MODE_ENABLED
        self.command = np.zeros(3)  # vx, vy [m/s] in the heading frame, wz [rad/s]
        self.gait = GaitState()
        self.w = dcm.omega(0.68)
        self.diag: dict = {}

    # -- interface ----------------------------------------------------------------------

    def reset(self, state: LowState, start_xy_yaw: tuple[float, float, float]) -> None:
        self.odometry.reset(state, start_xy_yaw)
        est = self.odometry.update(state)
        pin.centerOfMass(self.m, self.d, est.q)
        self.w = dcm.omega(float(self.d.com[0][2]))
        self.gait = GaitState(heading=float(start_xy_yaw[2]), pelvis_z=float(est.q[2]))
        self.ik.set_posture(pin_to_mj_qpos(self.table, est.q, self.ik_model.nq))

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """Velocity command in the robot's heading frame [m/s, m/s, rad/s]."""
        self.command = np.array([vx, vy, wz], dtype=float)

    def set_posture(self, qpos: np.ndarray) -> None:
        """Arm/waist posture the IK holds (MuJoCo qpos of the G1; legs ignored in effect)."""
        self.ik.set_posture(qpos)

    # -- one tick -----------------------------------------------------------------------

    def step(self, state: LowState, t_s: float) -> LowCmd:
        cfg, g = self.cfg, self.gait
        est = self.odometry.update(state)
        m, d = self.m, self.d
        pin.computeJointJacobians(m, d, est.q)
        pin.framesForwardKinematics(m, d, est.q)
        pin.centerOfMass(m, d, est.q, est.v)
        c, c_dot = d.com[0].copy(), d.vcom[0].copy()
        xi = dcm.dcm(c[:2], c_dot[:2], self.w)
        sole_p = {s: self.odometry.sole_world(s) for s in ("left", "right")}
        sole_yaw = {s: _yaw(d.oMf[self.sole[s]].rotation) for s in ("left", "right")}

        g.heading += self.command[2] * self.dt
        step = cfg.pelvis_height_rate_m_s * self.dt
        g.pelvis_z += float(np.clip(cfg.pelvis_height_m - g.pelvis_z, -step, step))
        moving = np.linalg.norm(self.command[:2]) > cfg.stop_speed_m_s or abs(self.command[2]) > 0.05
        g.t_phase_s += self.dt
        swing_side = None
        swing_pos = None
        swing_yaw = 0.0

        if g.phase == "stand":
            stance = ("left", "right")
            center = 0.5 * (sole_p["left"][:2] + sole_p["right"][:2])
            cop = xi + cfg.k_dcm_stand * (xi - center)
            contacts = self._split(cop, sole_p, sole_yaw, c)
            if moving:
                first = "right" if self.command[1] > 0 else "left"  # step toward a lateral command first
                self._enter(g, "shift", stance=first)
        elif g.phase == "shift":
            stance = ("left", "right")
            a = min(g.t_phase_s / cfg.shift_time_s, 1.0)
            center = 0.5 * (sole_p["left"][:2] + sole_p["right"][:2])
            target = (1 - a) * center + a * sole_p[g.stance][:2]
            cop = xi + cfg.k_dcm_stand * (xi - target)  # DCM feedback toward a reference moving onto the stance sole
            contacts = self._split(cop, sole_p, sole_yaw, c)
            if a >= 1.0:
                self._lift(g, OTHER[g.stance], sole_p, sole_yaw)
        elif g.phase == "single":
            stance = (g.stance,)
            sw = OTHER[g.stance]
            T = cfg.step_time_s
            if g.t_phase_s <= cfg.adjust_until * T:
                self._aim(g, xi, sole_p[g.stance], sole_yaw[g.stance], T - g.t_phase_s)
            ts = min(g.t_phase_s + cfg.swing_lead_s, T)
            swing_pos, swing_yaw, swing_vel = swing_point(g.liftoff_xy, g.target_xy, g.liftoff_yaw, g.target_yaw,
                                                          ts, T, cfg.step_height_m, self.odometry.floor_z)
            _, _, v_next = swing_point(g.liftoff_xy, g.target_xy, g.liftoff_yaw, g.target_yaw,
                                       min(ts + self.dt, T), T, cfg.step_height_m, self.odometry.floor_z)
            swing_acc = (v_next - swing_vel) / self.dt
            s_land = np.clip((g.t_phase_s + cfg.swing_lead_s - 0.7 * T) / (0.3 * T), 0.0, 1.0)
            swing_pos[2] -= cfg.landing_depth_m * s_land
            swing_side = sw
            cop = self._clip_to_sole(sole_p[g.stance][:2], sole_yaw[g.stance], sole_p[g.stance][:2])
            contacts = [(self.sole[g.stance], self._force(c, cop), cop)]
            if g.t_phase_s >= T:
                self.odometry.set_contacts(True, True)  # touchdown: the swing sole is anchored
                self._enter(g, "double", stance=sw)
        elif g.phase == "double":
            stance = ("left", "right")
            a = min(g.t_phase_s / max(cfg.double_support_s, 1e-6), 1.0)
            old = OTHER[g.stance]
            cop = (1 - a) * sole_p[old][:2] + a * sole_p[g.stance][:2]
            contacts = self._split(cop, sole_p, sole_yaw, c)
            if a >= 1.0:
                side_by_side = abs((_rot(sole_yaw[g.stance]).T @ (sole_p[old][:2] - sole_p[g.stance][:2]))[0]) < 0.03
                if not moving and side_by_side and np.linalg.norm(c_dot[:2]) < 0.15:
                    self._enter(g, "stand", stance=g.stance)
                else:
                    self._lift(g, old, sole_p, sole_yaw)
        else:  # pragma: no cover
            raise RuntimeError(g.phase)

        q_meas = pin_to_mj_qpos(self.table, est.q, self.ik_model.nq)
        q_des = self.ik.solve(q_meas, stance, swing_side, swing_pos, swing_yaw, g.pelvis_z, g.heading)
        dq_des = np.zeros(C.NUM_MOTORS)
        ddq_des = np.zeros(C.NUM_MOTORS)
        if swing_side is not None:
            # swing-leg feed-forward: joint rates and accelerations of the sole trajectory
            legs = self._leg_motors[swing_side]
            J = pin.getFrameJacobian(m, d, self.sole[swing_side], pin.LOCAL_WORLD_ALIGNED)[:, self.table.pin_v[legs]]
            Jd = J.T @ np.linalg.inv(J @ J.T + 1e-6 * np.eye(6))  # (6, 6) damped inverse
            dq_des[legs] = Jd @ np.concatenate([swing_vel, np.zeros(3)])
            ddq_des[legs] = Jd @ np.concatenate([swing_acc, np.zeros(3)])
        tau = contact_torques(m, d, est.q, est.v, self.table.pin_v, contacts, ddq_des)
        mc, sl = self.cmd.motor_cmd, self.table.motor
        mc.q[sl] = q_des[self.table.mj_qpos]
        mc.dq[sl] = dq_des
        mc.tau[sl] = tau
        mc.kp[sl] = self.kp
        mc.kd[sl] = self.kd
        self.diag = {"swing_des": None if swing_pos is None else swing_pos.copy(), "phase": g.phase, "stance": g.stance, "xi": xi, "com": c, "com_vel": c_dot,
                     "cop": np.asarray(cop), "target": g.target_xy.copy(), "steps": g.steps}
        return self.cmd

    # -- gait helpers --------------------------------------------------------------------

    def _enter(self, g: GaitState, phase: str, stance: str) -> None:
        g.phase, g.t_phase_s, g.stance = phase, 0.0, stance

    def _lift(self, g: GaitState, swing: str, sole_p, sole_yaw) -> None:
        stance = OTHER[swing]
        self.odometry.set_contacts(stance == "left", stance == "right")
        g.liftoff_xy = sole_p[swing].copy()
        g.liftoff_yaw = sole_yaw[swing]
        g.target_xy = sole_p[swing][:2].copy()
        g.target_yaw = sole_yaw[swing]
        g.steps += 1
        self._enter(g, "single", stance=stance)

    def _aim(self, g: GaitState, xi, p_stance, yaw_stance, t_left_s) -> None:
        """Capture-point step placement for the swing sole (see module docstring)."""
        cfg = self.cfg
        T = cfg.step_time_s + cfg.double_support_s
        swing_left = g.stance == "right"
        yaw_next = g.heading + self.command[2] * t_left_s
        yaw_next = yaw_stance + np.clip(np.arctan2(np.sin(yaw_next - yaw_stance), np.cos(yaw_next - yaw_stance)),
                                        -cfg.max_step_yaw_rad, cfg.max_step_yaw_rad)
        R = _rot(yaw_next)
        L = self.command[:2] * T  # heading frame
        b = R @ dcm.periodic_dcm_offset(L, cfg.step_width_m, swing_left, self.w, T)
        xi_td = dcm.dcm_after(xi, p_stance[:2], self.w, t_left_s + 0.5 * cfg.double_support_s)
        p_next = xi_td - b
        # clamp in the stance sole's frame: forward/backward reach and lateral width
        Rs = _rot(yaw_stance)
        rel = Rs.T @ (p_next - p_stance[:2])
        side = 1.0 if swing_left else -1.0
        rel[0] = np.clip(rel[0], -cfg.max_step_backward_m, cfg.max_step_forward_m)
        rel[1] = side * np.clip(side * rel[1], cfg.min_width_m, cfg.max_width_m)
        g.target_xy = p_stance[:2] + Rs @ rel
        g.target_yaw = float(yaw_next)

    def _force(self, c: np.ndarray, cop: np.ndarray) -> np.ndarray:
        f_xy = self.mass * self.w**2 * (c[:2] - cop)
        return np.array([f_xy[0], f_xy[1], self.mass * GRAVITY])

    def _clip_to_sole(self, p, yaw, center) -> np.ndarray:
        R = _rot(yaw)
        rel = R.T @ (np.asarray(p) - center)
        half_x = 0.5 * (C.SOLE_X_RANGE_M[1] - C.SOLE_X_RANGE_M[0]) - 0.015
        rel = np.array([np.clip(rel[0], -half_x, half_x), np.clip(rel[1], -C.SOLE_Y_HALF_M + 0.01, C.SOLE_Y_HALF_M - 0.01)])
        return center + R @ rel

    def _split(self, cop, sole_p, sole_yaw, c):
        """Two-sole contact list: the load split by where the CoP lies between the soles; each
        sole's own CoP is its centre plus the CoP's offset from the line between the soles."""
        pl, pr = sole_p["left"][:2], sole_p["right"][:2]
        d = pl - pr
        cop = np.asarray(cop, float)
        t = float(np.clip((cop - pr) @ d / max(d @ d, 1e-9), 0.0, 1.0))  # 1: all on the left sole
        offset = cop - (pr + t * d)
        force = self._force(c, cop)
        out = []
        for s, a in (("left", t), ("right", 1.0 - t)):
            if a > 1e-6:
                p_s = self._clip_to_sole(sole_p[s][:2] + offset, sole_yaw[s], sole_p[s][:2])
                out.append((self.sole[s], a * force, p_s))
        return out
