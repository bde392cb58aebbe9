"""Model-based walking controller for the torque-motor G1 (LowState in, LowCmd out), a pipeline of stages run in
order every control tick, each with its own config section (``walking.<section>.<field>`` in a scenario):

1. ``estimator`` (``estimator.py``): leg odometry fused with the accelerometer -> base state, CoM, CoM velocity;
2. gait clock (``schedule.py``; ``gait``, ``capture``): footsteps from the velocity command, phases
   stand/ds/ss, capture steps out of standing;
3. ``com`` (``dcm_plan.py``): the CoM reference from the DCM of the footsteps' ZMP over the next 1.6 s;
4. ``dcm`` (``dcm.py``): the measured DCM error against the plan, in the stance sole's frame;
5. ``step_adjust`` (``step_adjust.py``) and ``swing`` (``swing.py``): the swing target moved by the DCM error, the
   swing foot's trajectory;
6. reference IK (``control.ik.walking_ik``, mink; ``ik``, ``arms``): a kinematic reference robot follows the CoM
   reference, the planted feet and the swing -> joint targets q*, dq*;
7. ``cop``, ``feedforward`` (``feedforward.py``): feed-forward torques for the planned ground wrench at the
   reference ZMP moved by DCM feedback, with the inverse dynamics of the swing leg, waist and arms;
8. ``torso`` (``torso.py``): stance-hip torques against the pelvis tilt;
9. ``gains``: LowCmd = q*, dq*, tau with moderate leg gains.

No simulator ground truth anywhere: the controller reads LowState and its own estimates only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from models.config import NonNegative
from models.g1 import constants as C
from models.g1.joint_table import JointTable
from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState

from ..ik.walking_ik import WalkingIK, WalkingIkConfig
from ..kinematics import pin_to_mj_qpos
from ..numeric import index_or_slice
from . import gait as G
from .dcm import DcmConfig, DcmTracker
from .dcm_plan import ComPlanConfig, ComPlanner
from .estimator import EstimatorConfig, WalkingEstimator
from .feedforward import ContactFeedForward, CopConfig, FeedForwardConfig
from .schedule import CaptureConfig, GaitSchedule, heading_of
from .step_adjust import StepAdjustConfig, StepAdjuster
from .swing import SwingConfig, swing_point
from .torso import TorsoConfig, TorsoStabiliser


@dataclass
class ArmPostureConfig:
    """``walking.arms``: the arm posture the reference holds while walking, offsets from the stand pose taken at
    reset. Abducted, the swinging hands clear the hip links (with none they brush them, counted as self contacts)."""

    abduction_rad: float = 0.12  # shoulder roll outward beyond the stand pose
    ramp_s: NonNegative = 0.5  # the offsets blend in (smoothstep) over this time after reset


@dataclass
class LegGainsConfig:
    """``walking.gains``: the legs' PD gains (hip pitch, roll, yaw, knee, ankle pitch, roll); the rest default."""

    leg_kp: tuple[float, float, float, float, float, float] = (200.0, 200.0, 100.0, 250.0, 80.0, 60.0)
    leg_kd: tuple[float, float, float, float, float, float] = (15.0, 15.0, 5.0, 8.0, 2.0, 1.5)


@dataclass
class WalkingConfig:
    """The walker's stages, one section each; ``--set walking.<section>.<field>=...``."""

    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    gait: G.GaitParams = field(default_factory=G.GaitParams)
    capture: CaptureConfig = field(default_factory=CaptureConfig)
    com: ComPlanConfig = field(default_factory=ComPlanConfig)
    dcm: DcmConfig = field(default_factory=DcmConfig)
    step_adjust: StepAdjustConfig = field(default_factory=StepAdjustConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    ik: WalkingIkConfig = field(default_factory=WalkingIkConfig)
    arms: ArmPostureConfig = field(default_factory=ArmPostureConfig)
    cop: CopConfig = field(default_factory=CopConfig)
    feedforward: FeedForwardConfig = field(default_factory=FeedForwardConfig)
    torso: TorsoConfig = field(default_factory=TorsoConfig)
    gains: LegGainsConfig = field(default_factory=LegGainsConfig)

    # the flat names of the walker's settings before they had sections, for the error message of an old file
    RENAMED = {"odom_contact_point_m": "estimator.contact_point_m", "odom_imu": "estimator.imu",
               "base_vel_slew_m_s2": "estimator.vel_slew_m_s2", "dcm_filter_hz": "estimator.com_vel_filter_hz",
               "capture_dcm_m": "capture.dcm_m", "capture_shift_s": "capture.shift_s", "com_height_m": "com.height_m",
               "com_height_rate_m_s": "com.height_rate_m_s", "preview_dt_s": "com.dt_s",
               "preview_horizon_s": "com.horizon_s", "dcm_sole_frame": "dcm.sole_frame",
               "step_adjust_filter_hz": "dcm.error_filter_hz", "k_step": "step_adjust.k",
               "k_step_back": "step_adjust.k_back", "k_step_back_fast": "step_adjust.k_back_fast",
               "max_step_adjust_back_m": "step_adjust.max_back_m", "k_step_across": "step_adjust.k_across",
               "step_adjust_deadband_xy_m": "step_adjust.deadband_m", "step_adjust_from": "step_adjust.from_frac",
               "step_adjust_until": "step_adjust.until_frac", "max_step_adjust_m": "step_adjust.max_m",
               "step_adjust_rate_m_s": "step_adjust.rate_m_s", "step_adjust_max_reach_m": "step_adjust.max_reach_m",
               "step_adjust_max_reach_across_m": "step_adjust.max_reach_across_m", "step_timing": "step_adjust.timing",
               "step_timing_max_speed_m_s": "step_adjust.timing_max_speed_m_s",
               "min_swing_s": "step_adjust.min_swing_s", "min_swing_left_s": "step_adjust.min_swing_left_s",
               "step_timing_deficit_m": "step_adjust.timing_deficit_m", "step_height_m": "swing.height_m",
               "swing_lift_frac": "swing.lift_frac", "arm_abduction_rad": "arms.abduction_rad",
               "arm_posture_ramp_s": "arms.ramp_s", "k_cop": "cop.k_dcm", "cop_margin_x_m": "cop.margin_x_m",
               "cop_margin_y_m": "cop.margin_y_m", "cop_corner_cut": "cop.corner_cut",
               "swing_id": "feedforward.swing_id", "upper_id": "feedforward.upper_id",
               "swing_acc_filter_hz": "feedforward.acc_filter_hz", "torso_kp": "torso.kp", "torso_kd": "torso.kd",
               "swing_tilt_comp": "torso.swing_tilt_comp", "leg_kp": "gains.leg_kp", "leg_kd": "gains.leg_kd"}


@dataclass
class WalkingDiagnostics:
    """What the walker did on its last tick (its own estimates; frames: the odometry's world)."""

    phase: str  # stand | ds | ss
    stance: str  # the stance side (ss), the side the ZMP moves to (ds)
    t_in: float  # time into the phase [s]
    com_ref: np.ndarray  # (2,) planned CoM [m]
    com: np.ndarray  # (3,) measured CoM [m]
    com_vel: np.ndarray  # (3,) its filtered velocity [m/s]
    zmp_ref: np.ndarray  # (2,) planned ZMP [m]
    cop: np.ndarray  # (2,) commanded CoP (DCM feedback) [m]
    e_xi: np.ndarray  # (2,) DCM error [m]
    swing: np.ndarray | None  # (3,) the swing sole's reference position [m]
    swing_side: str | None
    steps: int
    captures: int


def build_ik_model() -> mujoco.MjModel:
    from models.g1.model import build_g1_spec

    return build_g1_spec().compile()


def solve_phase(n: int, plan_ticks: int) -> int:
    """The tick of each ``n`` on which the reference IK solves (it solves every ``n``-th tick). Where the CoM plan's
    period (``plan_ticks``) is a multiple of ``n``: the last, so that the plan's restarts (the first tick of each
    period), the solve's preparation (``WalkingIK.prepare``, the tick before) and the solve never meet."""
    return n - 1 if n >= 2 and plan_ticks % n == 0 else 0


class WalkingController:
    def __init__(self, pin_model: pin.Model, table: JointTable, control_dt_s: float,
                 cfg: WalkingConfig | None = None, ik_model: mujoco.MjModel | None = None):
        self.cfg = cfg = cfg or WalkingConfig()
        self.table, self.dt = table, control_dt_s
        self.estimator = WalkingEstimator(pin_model, table, control_dt_s, cfg.estimator)
        self.odometry = self.estimator.odometry
        self.ik_model = ik_model if ik_model is not None else build_ik_model()
        self.ik = WalkingIK(self.ik_model, cfg.ik)
        self.schedule = GaitSchedule(cfg.gait, cfg.capture, control_dt_s)
        self.com_plan = ComPlanner(cfg.com, cfg.gait, control_dt_s)
        self.dcm = DcmTracker(cfg.dcm, control_dt_s)
        self.stepper = StepAdjuster(cfg.step_adjust, cfg.gait, self.com_plan.w, control_dt_s)
        self.feedforward = ContactFeedForward(cfg.cop, cfg.feedforward, cfg.gait, self.estimator, table, control_dt_s)
        self._solve_phase = solve_phase(cfg.ik.period_ticks, self.com_plan.n_sub)
        self.torso = TorsoStabiliser(cfg.torso, self.estimator)
        kp = np.array(C.default_kp(), float)
        kd = np.array(C.default_kd(), float)
        kp[0:6] = kp[6:12] = cfg.gains.leg_kp
        kd[0:6] = kd[6:12] = cfg.gains.leg_kd
        self.kp, self.kd = kp, kd
        self.cmd = LowCmd(mode_pr=C.MODE_PR_PITCH_ROLL, mode_machine=C.MODE_MACHINE_G1_29DOF)
        self.cmd.motor_cmd.mode[table.motor] = MOTOR_MODE_ENABLED
        self._qpos_ix, self._qvel_ix = index_or_slice(table.mj_qpos), index_or_slice(table.mj_qvel)
        self._motor_ix = index_or_slice(table.motor)
        self.command = np.zeros(3)
        self.diagnostics: WalkingDiagnostics | None = None

    # -- interface ----------------------------------------------------------------------

    def reset(self, state: LowState, start_xy_yaw: tuple[float, float, float]) -> None:
        est, c, feet = self.estimator.reset(state, start_xy_yaw)
        self.floor_z = self.odometry.floor_z
        self.schedule.reset(feet)
        self.com_plan.reset(c)
        self.dcm.reset()
        self.feedforward.reset()
        q_mj = pin_to_mj_qpos(self.table, est.q, self.ik_model.nq)
        posture = q_mj.copy()  # arms held away from the hip links and thighs, which swing past the hands
        for side, sign in (("left", 1.0), ("right", -1.0)):
            posture[self.ik_model.joint(f"{side}_shoulder_roll_joint").qposadr[0]] += sign * self.cfg.arms.abduction_rad
        self.posture_from, self.posture_to = q_mj.copy(), posture
        self.t_reset = 0.0
        self.ik.reset(q_mj, posture if self.cfg.arms.ramp_s <= 0 else q_mj)
        self._ik_tick, self._last_solve = 0, -1
        self.stepper.offset = np.zeros(2)

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """Velocity command in the robot's heading frame [m/s, m/s, rad/s]."""
        self.command = np.array([vx, vy, wz], dtype=float)

    def set_posture(self, qpos: np.ndarray) -> None:
        """Arm/waist posture the reference holds (MuJoCo qpos of the G1; legs only weakly)."""
        self.ik.set_posture(qpos)

    def set_com_height(self, z_m: float | None) -> None:
        """CoM height to move to at ``com.height_rate_m_s`` (None: the walking height). Meant for standing (e.g.
        taller for a camera view); the plan assumes the walking height."""
        self.com_plan.z_goal = self.cfg.com.height_m if z_m is None else float(z_m)

    @property
    def com_height_reached(self) -> bool:
        return abs(self.com_plan.z - self.com_plan.z_goal) < 1e-3

    @property
    def standing(self) -> bool:
        return self.schedule.phase.kind == "stand"

    @property
    def phase(self) -> G.Phase:
        return self.schedule.phase

    @property
    def steps(self) -> int:
        return self.schedule.steps

    @property
    def captures(self) -> int:
        return self.schedule.captures

    @property
    def estimate(self):
        """The base estimate (``BaseEstimate``) of the last tick; None before the first."""
        return self.odometry.last

    # -- one tick -----------------------------------------------------------------------

    def _ramp_posture(self) -> None:
        ramp = self.cfg.arms.ramp_s
        if self.t_reset < ramp:
            self.t_reset += self.dt
            a = min(self.t_reset / ramp, 1.0)
            a = a * a * (3.0 - 2.0 * a)
            self.ik.set_posture(self.posture_from + a * (self.posture_to - self.posture_from))

    def _feet(self, ph: G.Phase, sched: GaitSchedule):
        """The soles' reference poses (planted, and the swing's after the step adjustment) and the swing side."""
        soles = {s: (np.array([ph.feet[s][0], ph.feet[s][1], self.floor_z]), float(ph.feet[s][2]))
                 for s in ("left", "right")}
        if ph.kind != "ss":
            return soles, None
        swing_side = G.OTHER[ph.to]
        if self.stepper.active(ph, sched.t_in):
            sched.t_in = self.stepper.adjust(ph, sched.t_in, self.com_plan.plan, self.dcm.e_xi_filt, self.dcm.turn,
                                             self.command)
        soles[swing_side] = self._swing_at(ph, sched.t_in)
        return soles, swing_side

    def _swing_at(self, ph: G.Phase, t_in: float) -> tuple[np.ndarray, float]:
        pos, yaw, _, _, _ = swing_point(ph.swing_from, ph.swing_to, t_in, ph.dur, self.cfg.swing.height_m,
                                        self.floor_z, lift_frac=self.cfg.swing.lift_frac)
        return pos, yaw

    def _reference(self, ph: G.Phase, t_in: float, c_ref, cd_ref, cdd_ref, soles: dict, swing_side: str | None):
        """The reference robot this tick (q_ref, v_ref): every ``ik.period_ticks`` ticks (on ``solve_phase``) the IK
        solves for the targets as they will be at the last tick before its next solve (the CoM's plan by its rate and
        acceleration, the swing along its trajectory), and the ticks between follow the solved velocity. Returns
        (q_ref, v_ref, the ticks the last solved velocity was held when it solved this tick, else 0)."""
        period = self.cfg.ik.period_ticks
        held = 0
        if self._ik_tick % period == self._solve_phase:
            lead = (period - 1) * self.dt
            c = c_ref + cd_ref * lead + 0.5 * cdd_ref * lead * lead
            if lead > 0 and swing_side is not None:
                soles = {**soles, swing_side: self._swing_at(ph, t_in + lead)}
            self.ik.solve(period * self.dt, np.array([c[0], c[1], self.com_plan.z]), soles, heading_of(ph, t_in + lead))
            held, self._last_solve = self._ik_tick - self._last_solve, self._ik_tick
        self._ik_tick += 1
        q_ref, v_ref = self.ik.advance(self.dt)
        if period > 1 and self._ik_tick % period == self._solve_phase:
            self.ik.prepare()  # the reference is now where the next tick's solve starts
        return q_ref, v_ref, held

    def step(self, state: LowState, t_s: float) -> LowCmd:
        self._ramp_posture()
        est, c_meas, v_meas = self.estimator.update(state)
        sched = self.schedule
        if sched.advance(self.command, self.dcm.e_xi_filt, self.odometry):
            self.stepper.new_swing(sched.phase)
        ph = sched.phase
        c_ref, cd_ref, cdd_ref, zmp_ref = self.com_plan.update(ph, sched.t_in, self.command)
        soles, swing_side = self._feet(ph, sched)
        self.dcm.update(ph, c_ref, cd_ref, c_meas, v_meas, self.com_plan.w, self.estimator)
        q_ref, v_ref, v_ref_new = self._reference(ph, sched.t_in, c_ref, cd_ref, cdd_ref, soles, swing_side)
        cop = self.feedforward.cop(zmp_ref, self.dcm)
        tau = self.feedforward.torques(ph, cop, cdd_ref, v_ref, est, swing_side, self.command, v_ref_new)
        q_des = q_ref[self._qpos_ix].copy()
        dq_des = v_ref[self._qvel_ix].copy()
        self.torso.apply(ph, cop, self.ik.pelvis_rotation(), est, swing_side, tau, q_des)
        mc, sl = self.cmd.motor_cmd, self._motor_ix
        mc.q[sl] = q_des
        mc.dq[sl] = dq_des
        mc.tau[sl] = tau
        mc.kp[sl] = self.kp
        mc.kd[sl] = self.kd
        self.diagnostics = WalkingDiagnostics(ph.kind, ph.to, sched.t_in, c_ref, c_meas, v_meas, zmp_ref, cop,
                                              self.dcm.e_xi, None if swing_side is None else soles[swing_side][0],
                                              swing_side, sched.steps, sched.captures)
        return self.cmd
