"""Model-based walking controller for the torque-motor G1 (LowState in, LowCmd out).

Per control tick (no simulator ground truth anywhere):

1. leg odometry (IMU + encoders + this controller's contact schedule), its position fused with the accelerometer
   (``control.estimation.ImuLegFilter``, slipping stance feet), its velocity gated by the accelerometer (a rocking
   sole's spikes cut, ``base_vel_slew_m_s2``) -> base state, CoM, DCM;
2. gait schedule (``gait``): footsteps from the velocity command, phases stand/ds/ss, and the
   ZMP reference over the next 1.6 s;
3. the CoM reference (every 10 ms, interpolated) from the DCM of the footsteps' ZMP (``dcm_plan``; LIPM
   preview control, ``preview``, with ``com_plan=preview``);
4. a kinematic reference robot (``control.ik.walking_ik``, mink) follows the CoM reference,
   the planted feet and the swing trajectory (``swing``) -> joint targets q*, dq*;
5. feed-forward torques tau = g(q) - J^T w (``control.balance.contact_torques``), with the inverse dynamics of the
   swing leg's and the waist's and arms' reference accelerations (``swing_id``, ``upper_id``), for the
   planned ground wrench: vertical m g, horizontal m c_ddot_ref, at the reference ZMP moved by
   DCM feedback (the ankle strategy), split between the soles in double support;
6. balance feedback on the footsteps: the measured DCM error (relative to the stance foot)
   shifts the swing target (step adjustment), and the DCM plan moves with it, which is what recovers
   pushes while walking; standing (or in the last weight shift), an error past ``capture_dcm_m`` starts a capture
   step;
7. LowCmd = q*, dq*, tau, with moderate leg gains (``WalkingConfig.leg_kp/kd``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from models.config import ConfigError
from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState
from models.g1 import constants as C
from models.g1.joint_table import JointTable

from ..balance import GRAVITY, contact_torques
from ..estimation import ImuFusionConfig, LegOdometry
from ..ik.walking_ik import WalkingIK, WalkingIkConfig
from ..kinematics import SOLE_FRAMES, pin_to_mj_qpos
from . import gait as G
from .dcm import dcm_error, omega
from .dcm_plan import DcmPlan
from .preview import LipmPreview, preview_gains
from .swing import swing_point


SOLE_HALF_X_M = 0.5 * (C.SOLE_X_RANGE_M[1] - C.SOLE_X_RANGE_M[0])  # the sole's support patch, half its length
MIN_FEET_APART_M = 0.15  # an adjusted swing target lands at least this far across the stance sole


@dataclass
class WalkingConfig:
    """Gait, feedback and gains; every field tunable with ``--set walking.<field>=...``."""

    com_height_m: float = 0.66
    com_height_rate_m_s: float = 0.05
    # Arm posture the reference holds while walking: offsets from the stand pose taken at reset (shoulder pitch 0.2,
    # roll +-0.2, elbow 1.28, the hands hanging beside the hip links ~2 cm away). With no offsets the hand boxes brush
    # the hip pitch/roll links while walking and turning (mj_geomDistance, scripts/arm_clearance.py: walk_sequence
    # min -0.2 mm; counted as self contacts). Hands turned outward (shoulder yaw 0.4, wrist yaw 0.3) clear them
    # (walk_sequence min 4.5 cm, vel/yaw-rate RMS 0.077/0.137) but reach 10 cm further out (hand box edge 0.28 ->
    # 0.38 m from the pelvis): in explore (4 seeds with hand-obstacle contacts or falls, footprint check 0.35 m) 2/4
    # collision-free against 4/4 with the hands in, so those offsets default to 0. walk_sequence at 0.45 m/s is
    # marginal to any arm change: it fell with elbow flex 0.58-0.78 (shoulder pitch -0.1/-0.2) and with wrist/
    # shoulder yaw 0.2/0.3 and 0.35/0.45.
    # shoulder roll outward beyond the stand pose: 0.12 since the momentum task swings the arms (2026-12-15, third
    # session): with 0 the swinging hands hit the hip links in every walk_path run (10 self contacts); the walker
    # before fell on walk_sequence with 0.12 and 0.25
    arm_abduction_rad: float = 0.12
    arm_shoulder_pitch_rad: float = 0.0  # added to both shoulder pitches (negative: upper arms forward)
    arm_elbow_flex_rad: float = 0.0  # elbow flexion beyond the stand pose (the G1 elbow flexes toward negative angles)
    arm_shoulder_yaw_rad: float = 0.0  # shoulder yaw, hands turned outward (left +, right -)
    arm_wrist_yaw_rad: float = 0.0  # wrist yaw, hands tilted outward about the forearm's forward axis (left +, right -)
    arm_posture_ramp_s: float = 0.5  # the arm offsets blend in (smoothstep) over this time after reset
    step_height_m: float = 0.06
    preview_dt_s: float = 0.01
    preview_horizon_s: float = 1.6
    preview_r: float = 1e-6
    # the CoM reference: "preview" (LIPM preview control, ``preview``) or "dcm" (the footstep plan's DCM, recomputed
    # every period, ``dcm_plan``; with it the step adjustment moves the reference DCM along with the foot)
    com_plan: str = "dcm"
    k_cop: float = 2.5  # CoP offset = k_cop * (DCM error) [m/m]
    # the commanded CoP stays this far inside the sole's support patch, along it. 0.025 (sixth session) keeps the
    # sole off its toe and heel edges at 0.5 m/s (10 s there: yaw-rate RMS 0.163 -> 0.096; the done sequence's 12
    # neighbours all pass) but loses pushes: walk_random 0-149 141/150 with 4 falls against 143/150 with 1
    # (control/locomotion/README.md)
    cop_margin_x_m: float = 0.015
    cop_margin_y_m: float = 0.01  # ... and across it
    # ... and off its corners: in the patch's half sizes (u, v in [-1, 1]) the CoP keeps |u| + |v| <= 2 - cut (0: the
    # rectangle; 1: the diamond). A sole on its corner stands on one contact sphere, which holds no yaw moment:
    # walk_random seeds 30 and 116 after their pushes, a corner-clipped CoP 31% / 58% of single support with the
    # stance sole turning at 1.3-1.4 rad/s, against 0.06-0.26 rad/s unclipped or clipped on one axis. 0.5 (fourteenth
    # session): at the lateral edge the CoP goes at most half way to the toe or heel; walk_random 0-99 mean yaw-rate
    # RMS 0.079 -> 0.069, 98 of 100 either way. 0.3 (the default since the sixteenth session; at the
    # lateral edge 0.7 of the way): walk_random 0-249 249 with no fall against 246 with one on 0.5, the same machine
    # and day, at a 4-7% higher mean yaw-rate RMS; 0.7 fell three times on 0-99 (control/locomotion/README.md). It
    # fades to 0 over the gait's fast-walking speeds (0.5 -> 0.6 m/s forward, ``GaitParams.fast_share``): at 0.6 m/s
    # the toe is needed (bench 0.164 / 0.199 against 0.109 / 0.153, and 0.65 fell at 4.6 s)
    cop_corner_cut: float = 0.3
    dcm_filter_hz: float = 20.0  # first-order low-pass on the measured CoM velocity
    torso_kp: float = 300.0  # stance-hip torque per rad of pelvis roll/pitch error [N m/rad]
    torso_kd: float = 30.0  # ... per rad/s of pelvis angular rate (IMU gyro) [N m s/rad]
    swing_id: bool = True  # inverse dynamics of the swing leg's reference acceleration in the feed-forward
    swing_acc_filter_hz: float = 25.0
    # ... and of the waist's and arms' (the momentum task's counter-swing; the PD alone lags it: arm error 0.040 against
    # 0.015 rad at 0.4 m/s). Tenth session: walk_random 0-99 97/100 (2 falls) against 94 (1), 200-249 50/50
    # against 48 (1); walk_sequence 0.070 / 0.110 against 0.081 / 0.135 (control/locomotion/README.md)
    upper_id: bool = True
    retarget_until: float = 0.0  # fraction of the swing up to which its target follows the current command (0: off)
    swing_lift_frac: float = 0.05  # fraction of the swing at each end with vertical motion only (lift-off, touchdown)
    swing_tilt_comp: bool = True  # swing hip counter-rotates the measured pelvis tilt (foot stays level)
    # compare the measured DCM with the reference in the stance sole's own frame (its measured yaw against the
    # planned one), and turn the planned CoP with it, so a robot turned about its stance sole by slip has no DCM
    # error from the turn alone: walk_random 36/50 against 27/50 in the plan's axes (False). Its stance feet
    # creep forward ~1 cm per step, which kinematic odometry cannot see; ``odom_imu`` does
    dcm_sole_frame: bool = True
    # step adjustment. com_plan=dcm: the swing target moves by k_step x (the DCM error against the plan with the
    # nominal foothold, past the per-axis deadband) / s, s the reference DCM's shift per metre of foothold, so the
    # reference takes that share of the error; com_plan=preview (legacy, hurt every walk it was tried on): k_step x
    # the DCM error predicted at touchdown [m/m]
    k_step: float = 0.3
    # com_plan=dcm: the gain on errors behind the stance sole's forward axis (the DCM behind its plan: a shorter or
    # backward step), and the most such a step moves back [m] (0: k_step and max_step_adjust_m). Walking 0.3 m/s,
    # a 0.5 m/s backward push with k_step 0.3 and 0.12 m only shortened the steps to beside the stance foot while
    # the DCM error grew (push_sweep.py --dv 0.5: backward 3 of 9 survived, 24 of 36 in all). 0.6 and 0.25 m
    # (thirteenth session): 9 of 9, 30 of 36, and walk_random 0-99 98 with no fall against 97 with one, 100-199
    # 98 against 98 (the same two misses); 1.0 overshot (the ankle acts too) and passed 94 of 0-99
    # (control/locomotion/README.md).
    k_step_back: float = 0.6
    # ... the gain behind from the end of the gait's fast-walking speeds (``fast_speed_m_s``, 0.6 m/s) on, faded to
    # linearly from k_step_back over them (0: k_step). A trade between falls and tracking at speed: over 48 fast
    # cases (``scripts/fast_eval.py``, two phase samples) 0.3 falls 6 times, 0.45 4, 0.6 2, and on the 40 cases all
    # three survive the velocity / yaw-rate RMS is 0.117 / 0.164, 0.124 / 0.179, 0.137 / 0.204. 0.6 since the
    # seventeenth session (k_step, 0.3, from the thirteenth, when the full gain shortened the steps at 0.65 m/s:
    # 0.54 achieved against 0.63; now 0.64-0.69)
    k_step_back_fast: float = 0.6
    max_step_adjust_back_m: float = 0.25
    # com_plan=dcm: the gain on errors across the stance sole (0: k_step). The ankle holds +-1.5 cm across against
    # +-7 cm along, so the share the step leaves to it sideways stays in the DCM for several steps. 0.5 since the
    # nineteenth session (2026-12-22; k_step 0.3 before): walk_random 0-249 250 pass with no fall against 249 (seed 0,
    # pushed sideways 1.4 s into a start, passes: 0.097 / 0.094 against 0.117 / 0.160), 0.5 m/s pushes walking 0.3
    # m/s 36 of 36 against 34, scripts/fast_eval.py 0 falls of 72 against 1; the done sequence 0.073 / 0.095 against
    # 0.067 / 0.086 (its 12 neighbours pass). 0.7 on the fifteenth session's walker lost two seeds of 0-99
    # (control/locomotion/README.md)
    k_step_across: float = 0.5
    step_adjust_deadband_m: float = 0.03  # com_plan=preview: predicted errors below this do not move the foot
    step_adjust_deadband_xy_m: tuple = (0.06, 0.04)  # com_plan=dcm: along and across the stance sole
    step_adjust_growth: bool = False  # com_plan=preview: scale the DCM error by exp(omega t_left), CoP held
    step_adjust_predict: bool = True  # com_plan=preview: the touchdown error with the ankle's CoP clipped to the sole
    step_adjust_filter_hz: float = 10.0  # low-pass on the DCM error used for stepping (touchdown impacts)
    step_adjust_from: float = 0.15  # fraction of the swing before which the target is not moved
    step_adjust_until: float = 0.6  # fraction of the swing after which the target freezes
    max_step_adjust_m: float = 0.12  # 0.08 until the eleventh session (with the lateral reach below)
    # com_plan=dcm: the adjusted swing target moves at most this fast [m/s] (0: at once). Without it the target can
    # jump back and forth by up to 8 cm within a swing where the error crosses the deadband (after a push); the swing
    # foot's reference jerks with it and the stance sole yaws up to 0.3 rad. 0.5 gives walk_random 96/100 against
    # 93/100 (mean yaw-rate RMS 0.086 against 0.093), but is worse on the done sequence and 12 one-parameter
    # neighbours of it (0 of 13 pass, 2 falls, against 3 of 13, 1 fall; momentum task 100), whose 0.5 m/s segment
    # needs quick adjustments; so it is off (control/locomotion/README.md)
    step_adjust_rate_m_s: float = 0.0
    # com_plan=dcm: an adjusted landing at most this far from the stance sole (or the nominal distance, if longer):
    # at 0.5 m/s the nominal step is already 0.32 m, and 8 cm more tripped the walker (0: no limit)
    step_adjust_max_reach_m: float = 0.31
    # ... and across the stance sole at most this far (0: the same): a lateral push needs a wider step than the
    # forward reach allows (0.237 m apart nominal, 0.31 leaves 7 cm; walk_random seeds 162 and 191 fell stepping
    # out 7 cm against a 0.2-0.3 m DCM error, and pass with 0.40 and max_step_adjust_m 0.12)
    step_adjust_max_reach_across_m: float = 0.40
    # com_plan=dcm: step timing. Where the step adjustment cannot go as far as the DCM error asks (clipped to
    # max_step_adjust_m or the reach, or into the stance leg), the swing lands sooner: an error that grows as
    # exp(omega t) needs ln(asked / allowed) / omega less time to fit the step (the first step inward, where no
    # landing fits, lands as soon as it may so that the next can step out). The swing is time-warped (its progress
    # kept, the rest run faster) and never lengthened; it lasts at least ``min_swing_s`` and lands at least
    # ``min_swing_left_s`` after the decision. On by default since the sixteenth session, with the gate below: the
    # 0.5 m/s pushes walking 0.3 m/s 34/36 against 28/36, walk_random 0-99 99 with no fall either way
    # (control/locomotion/README.md)
    step_timing: bool = True
    # ... only while the commanded planar speed is at most this [m/s] (0: at any speed). Ungated, walk_random seed
    # 29 fell (pushed while walking 0.48 m/s; its swings cut to 0.24 s while the lateral DCM error grew step by
    # step): 97 of 0-99 against 99
    step_timing_max_speed_m_s: float = 0.35
    # capture step out of standing or the last weight shift: once the measured DCM error (against the stand's
    # reference, in the heading frame) exceeds (along, across) [m], the ZMP shifts onto the sole away from the error
    # over ``capture_shift_s`` and the other foot steps (where the step adjustment puts it), then the gait squares
    # up and stands again. The ankle alone holds less than the soles' span: walk_random seed 116 stood with a
    # 0.11 m lateral error and tipped over the outer edge 1.6 s later. (0, 0): off
    capture_dcm_m: tuple = (0.06, 0.06)
    capture_shift_s: float = 0.1
    min_swing_s: float = 0.22
    min_swing_left_s: float = 0.06
    step_timing_deficit_m: float = 0.01  # the landing is this much short of what is asked before it comes sooner
    # leg odometry: the point of the stance sole that stays put, (forward of the sole centre, towards the other
    # foot) [m]: the front inner contact sphere of the sole (ankle-roll frame (0.12, +-0.03)), about which the stance
    # foot yaws every step (measured, see README); (0, 0)
    # anchors the sole centre
    odom_contact_point_m: tuple = (0.085, 0.03)
    # the base position from the accelerometer fused with the leg kinematics (``control.estimation.ImuLegFilter``)
    # instead of the kinematics alone (``odom_imu.enabled=false``); the controller's base velocity stays the
    # kinematic one either way
    odom_imu: ImuFusionConfig = field(default_factory=ImuFusionConfig)
    # the base velocity: kinematic (0) or the kinematics below this frequency and the accelerometer above it
    # (``LegOdometry``'s complementary filter) [Hz]; built in the tenth session, off (walk_random 200-249: 3 falls)
    base_vel_crossover_hz: float = 0.0
    # ... or gated (default; takes precedence): the accelerometer's prediction pulled toward the kinematics by at most
    # this acceleration [m/s^2] (0: off). A rocking stance sole read as 1-3 m/s spikes of base velocity after pushes
    # (walk_random seed 69), which drove the CoP feedback and the step adjustment: seeds 22, 69, 115 fell without it
    base_vel_slew_m_s2: float = 10.0
    leg_kp: tuple = (200.0, 200.0, 100.0, 250.0, 80.0, 60.0)  # hip p/r/y, knee, ankle p/r
    leg_kd: tuple = (15.0, 15.0, 5.0, 8.0, 2.0, 1.5)
    gait: G.GaitParams = field(default_factory=G.GaitParams)
    ik: WalkingIkConfig = field(default_factory=WalkingIkConfig)

    @property
    def cop_half_m(self) -> np.ndarray:
        """Half sizes (along, across) of the rectangle the commanded CoP is clipped to, in the sole's frame."""
        return np.array([SOLE_HALF_X_M - self.cop_margin_x_m, C.SOLE_Y_HALF_M - self.cop_margin_y_m])

    def validate(self, path: str) -> None:
        if self.com_plan not in ("preview", "dcm"):
            raise ConfigError(f"{path}.com_plan: must be 'preview' or 'dcm', got {self.com_plan!r}")
        for k, half in (("cop_margin_x_m", SOLE_HALF_X_M), ("cop_margin_y_m", C.SOLE_Y_HALF_M)):
            v = getattr(self, k)
            if not 0.0 <= v < half:
                raise ConfigError(f"{path}.{k}: must be in [0, {half:g}) (the sole's support patch half size), got {v}")
        cap = self.capture_dcm_m
        if len(cap) != 2 or not all(isinstance(x, (int, float)) and x >= 0 for x in cap):
            raise ConfigError(f"{path}.capture_dcm_m: must be two numbers >= 0 (along, across; [0, 0]: off), got {cap}")
        if not self.capture_shift_s > 0:
            raise ConfigError(f"{path}.capture_shift_s: must be > 0, got {self.capture_shift_s}")
        if not 0.0 <= self.cop_corner_cut <= 1.0:
            raise ConfigError(f"{path}.cop_corner_cut: must be in [0, 1] (0: the rectangle, 1: the diamond), "
                              f"got {self.cop_corner_cut}")
        zero_means = {"base_vel_slew_m_s2": "off", "base_vel_crossover_hz": "off",
                      "step_adjust_max_reach_across_m": "step_adjust_max_reach_m", "k_step_back": "k_step",
                      "max_step_adjust_back_m": "max_step_adjust_m", "k_step_across": "k_step",
                      "step_timing_max_speed_m_s": "any speed", "k_step_back_fast": "k_step"}
        for k, zero in zero_means.items():
            if not getattr(self, k) >= 0:
                raise ConfigError(f"{path}.{k}: must be >= 0 (0: {zero}), got {getattr(self, k)}")


def _yaw(R: np.ndarray) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


def build_ik_model() -> mujoco.MjModel:
    from models.g1.model import build_g1_spec

    return build_g1_spec().compile()


class WalkingController:
    def __init__(self, pin_model: pin.Model, table: JointTable, control_dt_s: float,
                 cfg: WalkingConfig | None = None, ik_model: mujoco.MjModel | None = None):
        self.cfg = cfg = cfg or WalkingConfig()
        self.m = pin_model
        self.d = pin_model.createData()
        self.table = table
        self.dt = control_dt_s
        cx, cy = cfg.odom_contact_point_m
        self.odometry = LegOdometry(pin_model, table, {"left": (cx, -cy, 0.0), "right": (cx, cy, 0.0)},
                                    imu=cfg.odom_imu, dt_s=control_dt_s,
                                    velocity_crossover_hz=cfg.base_vel_crossover_hz,
                                    velocity_slew_m_s2=cfg.base_vel_slew_m_s2)
        self.ik_model = ik_model if ik_model is not None else build_ik_model()
        self.ik = WalkingIK(self.ik_model, cfg.ik)
        self.mass = float(pin.computeTotalMass(pin_model))
        self.sole = {s: pin_model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")}
        kp = np.array(C.default_kp(), float)
        kd = np.array(C.default_kd(), float)
        kp[0:6] = kp[6:12] = cfg.leg_kp
        kd[0:6] = kd[6:12] = cfg.leg_kd
        self.kp, self.kd = kp, kd
        self.cmd = LowCmd(mode_pr=C.MODE_PR_PITCH_ROLL, mode_machine=C.MODE_MACHINE_G1_29DOF)
        self.cmd.motor_cmd.mode[table.motor] = MOTOR_MODE_ENABLED
        self.command = np.zeros(3)
        self.gains = preview_gains(cfg.preview_dt_s, cfg.com_height_m, cfg.preview_horizon_s, r=cfg.preview_r)
        self.n_sub = max(1, int(round(cfg.preview_dt_s / control_dt_s)))
        self.diag: dict = {}

    # -- interface ----------------------------------------------------------------------

    def reset(self, state: LowState, start_xy_yaw: tuple[float, float, float]) -> None:
        self.odometry.reset(state, start_xy_yaw)
        est = self.odometry.update(state)
        m, d = self.m, self.d
        pin.framesForwardKinematics(m, d, est.q)
        c = pin.centerOfMass(m, d, est.q).copy()
        feet = {}
        for s in ("left", "right"):
            p = self.odometry.sole_world(s)
            feet[s] = np.array([p[0], p[1], _yaw(d.oMf[self.sole[s]].rotation)])
        self.floor_z = self.odometry.floor_z
        self.phase = G.Phase("stand", np.inf, G.mid(feet), G.mid(feet), feet=feet)
        self.t_in = 0.0
        self.tick = 0
        if self.cfg.com_plan == "dcm":
            self.preview = DcmPlan(self.cfg.preview_dt_s, omega(self.cfg.com_height_m), len(self.gains.Gd), c[:2])
        else:
            self.preview = LipmPreview(self.gains, c[:2])
        self.turn = 0.0
        self.com_z = float(c[2])
        self.com_z_goal = self.cfg.com_height_m
        q_mj = pin_to_mj_qpos(self.table, est.q, self.ik_model.nq)
        posture = q_mj.copy()  # arms held away from the hip links and thighs, which swing past the hands
        cfg = self.cfg
        for side, sign in (("left", 1.0), ("right", -1.0)):
            for joint, offset in (("shoulder_roll", sign * cfg.arm_abduction_rad),
                                  ("shoulder_pitch", cfg.arm_shoulder_pitch_rad),
                                  ("shoulder_yaw", sign * cfg.arm_shoulder_yaw_rad),
                                  ("wrist_yaw", sign * cfg.arm_wrist_yaw_rad),
                                  ("elbow", -cfg.arm_elbow_flex_rad)):
                posture[self.ik_model.joint(f"{side}_{joint}_joint").qposadr[0]] += offset
        self.posture_from, self.posture_to = q_mj.copy(), posture
        self.t_reset = 0.0
        self.ik.reset(q_mj, posture if cfg.arm_posture_ramp_s <= 0 else q_mj)
        self.steps = 0
        self.captures = 0
        self.swing_offset = np.zeros(2)
        self.e_xi_last = np.zeros(2)
        self.e_xi_filt = np.zeros(2)
        self.v_filt = np.zeros(3)
        self.v_prev = np.zeros(C.NUM_MOTORS)
        self.acc_filt = np.zeros(C.NUM_MOTORS)

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """Velocity command in the robot's heading frame [m/s, m/s, rad/s]."""
        self.command = np.array([vx, vy, wz], dtype=float)

    def set_posture(self, qpos: np.ndarray) -> None:
        """Arm/waist posture the reference holds (MuJoCo qpos of the G1; legs only weakly)."""
        self.ik.set_posture(qpos)

    def set_com_height(self, z_m: float | None) -> None:
        """CoM height to move to at ``com_height_rate_m_s`` (None: the walking height). Meant for
        standing (e.g. taller for a camera view); the gait's preview gains assume the walking height."""
        self.com_z_goal = self.cfg.com_height_m if z_m is None else float(z_m)

    @property
    def com_height_reached(self) -> bool:
        return abs(self.com_z - self.com_z_goal) < 1e-3

    @property
    def standing(self) -> bool:
        return self.phase.kind == "stand"

    # -- one tick -----------------------------------------------------------------------

    def _advance_phase(self) -> None:
        ph = self.phase
        self.t_in += self.dt
        if self._capture_due(ph):
            self._start_capture(ph)
            return
        if ph.kind == "stand":
            if not G.moving(self.command, self.cfg.gait):
                return
            self.t_in = ph.dur = 0.0
        elif self.t_in < ph.dur - 1e-9:
            return
        nxt = G.next_phase(ph, G.feet_after(ph), self.command, self.cfg.gait)
        # Odometry contact schedule: through double support the old stance foot stays the only
        # anchor (the landing foot settles and may slide); at lift-off of the old foot the new
        # stance foot is anchored where the kinematics from the old one put it.
        if nxt.kind == "ss":
            self.odometry.set_contacts(True, True)
            self.odometry.set_contacts(nxt.to == "left", nxt.to == "right")  # lift-off
            self.steps += 1
            self.swing_offset = np.zeros(2)
            self.swing_nominal = nxt.swing_to.copy()
        elif nxt.kind == "stand":
            self.odometry.set_contacts(True, True)
        self.t_in = self.t_in - ph.dur if nxt.kind != "stand" else 0.0
        self.phase = nxt

    def step(self, state: LowState, t_s: float) -> LowCmd:
        cfg = self.cfg
        if self.t_reset < cfg.arm_posture_ramp_s:
            self.t_reset += self.dt
            a = min(self.t_reset / cfg.arm_posture_ramp_s, 1.0)
            a = a * a * (3.0 - 2.0 * a)
            self.ik.set_posture(self.posture_from + a * (self.posture_to - self.posture_from))
        est = self.odometry.update(state)
        m, d = self.m, self.d
        pin.computeJointJacobians(m, d, est.q)
        pin.framesForwardKinematics(m, d, est.q)
        pin.centerOfMass(m, d, est.q, est.v)
        c_meas = d.com[0].copy()
        a = 1.0 - np.exp(-2 * np.pi * cfg.dcm_filter_hz * self.dt)
        self.v_filt += a * (d.vcom[0] - self.v_filt)
        v_meas = self.v_filt.copy()

        self._advance_phase()
        ph = self.phase
        # preview control every preview period
        sub = self.tick % self.n_sub
        if sub == 0:
            ref = G.zmp_preview(ph, self.t_in, self.command, cfg.gait, cfg.preview_dt_s, self.preview.horizon + 1)
            self.preview.step(ref)
        x = self.preview.sample(sub * self.dt)
        self.tick += 1
        c_ref, cd_ref, cdd_ref = x[0], x[1], x[2]
        w = omega(cfg.com_height_m)
        zmp_ref = c_ref - cdd_ref / w**2
        dz = cfg.com_height_rate_m_s * self.dt
        self.com_z += float(np.clip(self.com_z_goal - self.com_z, -dz, dz))

        # feet: planted poses and the swing trajectory
        soles = {}
        swing_side = None
        for s in ("left", "right"):
            f = ph.feet[s]
            soles[s] = (np.array([f[0], f[1], self.floor_z]), float(f[2]))
        if ph.kind == "ss":
            swing_side = G.OTHER[ph.to]
            if self.t_in <= cfg.retarget_until * ph.dur:
                self.swing_nominal = G.step_target(ph.feet[ph.to], swing_side, self.command, cfg.gait)
                ph.swing_to = self.swing_nominal.copy()
            if cfg.step_adjust_from * ph.dur <= self.t_in <= cfg.step_adjust_until * ph.dur and cfg.k_step > 0:
                if cfg.com_plan == "dcm":
                    self._adjust_step_dcm(ph)
                else:
                    self._adjust_step(ph, e_xi_prev=self.e_xi_filt, w=w)
            target = ph.swing_to
            pos, yaw, vel, _, acc = swing_point(ph.swing_from, target, self.t_in, ph.dur, cfg.step_height_m,
                                                self.floor_z, lift_frac=cfg.swing_lift_frac)
            soles[swing_side] = (pos, yaw)
        heading = self._heading(ph)

        # DCM error relative to the (reference / measured) support point
        anchor = ph.to if ph.kind in ("ss", "ds") else None
        if anchor is not None:
            off_ref = ph.feet[anchor][:2]
            off_meas = self.odometry.sole_world(anchor)[:2]
        else:
            off_ref = G.mid(ph.feet)
            off_meas = 0.5 * (self.odometry.sole_world("left")[:2] + self.odometry.sole_world("right")[:2])
        xi_ref = c_ref + cd_ref / w - off_ref
        xi_meas = c_meas[:2] + v_meas[:2] / w - off_meas
        turn = 0.0  # the stance sole's measured minus planned yaw
        if cfg.dcm_sole_frame and anchor is not None:
            turn = G.wrap(self._sole_pose(anchor)[1] - ph.feet[anchor][2])
        e_xi = dcm_error(xi_meas, xi_ref, turn)
        self.turn = turn
        self.e_xi_last = e_xi
        a_e = 1.0 - np.exp(-2 * np.pi * cfg.step_adjust_filter_hz * self.dt)
        self.e_xi_filt += a_e * (e_xi - self.e_xi_filt)

        q_ref, v_ref = self.ik.step(self.dt, np.array([c_ref[0], c_ref[1], self.com_z]), soles, heading)

        # feed-forward torques for the planned ground wrench, CoP moved by DCM feedback
        if turn:
            cop = off_meas + G.rot(turn) @ (zmp_ref - off_ref) + cfg.k_cop * e_xi
        else:
            cop = zmp_ref + (off_meas - off_ref) + cfg.k_cop * e_xi
        force = np.array([self.mass * cdd_ref[0], self.mass * cdd_ref[1], self.mass * GRAVITY])
        if ph.kind == "ss":
            st = ph.to
            contacts = [(self.sole[st], force, self._clip_to_sole(cop, st))]
        else:
            contacts = self._split(cop, force)
        acc = (v_ref[self.table.mj_qvel] - self.v_prev) / self.dt
        self.v_prev = v_ref[self.table.mj_qvel].copy()
        a = 1.0 - np.exp(-2 * np.pi * cfg.swing_acc_filter_hz * self.dt)
        self.acc_filt += a * (acc - self.acc_filt)
        ddq = None
        if cfg.swing_id and swing_side is not None:
            ddq = np.zeros(C.NUM_MOTORS)
            legs = slice(0, 6) if swing_side == "left" else slice(6, 12)
            ddq[legs] = self.acc_filt[legs]
        if cfg.upper_id:
            ddq = np.zeros(C.NUM_MOTORS) if ddq is None else ddq
            upper = slice(len(C.LEG_JOINTS), C.NUM_MOTORS)  # waist and arms
            ddq[upper] = self.acc_filt[upper]
        tau = contact_torques(m, d, est.q, est.v, self.table.pin_v, contacts, ddq)

        q_des = q_ref[self.table.mj_qpos].copy()
        dq_des = v_ref[self.table.mj_qvel].copy()
        # pelvis tilt (IMU) relative to the reference pelvis: rotation vector in the pelvis frame
        R_ref = self.ik.conf.get_transform_frame_to_world("pelvis", "body").rotation().as_matrix()
        R_meas = pin.Quaternion(np.array(est.q[3:7])).toRotationMatrix()  # from a vector: xyzw
        tilt = pin.log3(R_ref.T @ R_meas)
        gyro = est.v[3:6]
        load = self._load_share(ph, cop)
        for s, i0 in (("left", 0), ("right", 6)):
            # hip pitch = motor i0, hip roll = i0 + 1
            tau[i0] += load[s] * (cfg.torso_kp * tilt[1] + cfg.torso_kd * gyro[1])
            tau[i0 + 1] += load[s] * (cfg.torso_kp * tilt[0] + cfg.torso_kd * gyro[0])
            if cfg.swing_tilt_comp and s == swing_side:
                q_des[i0] -= tilt[1]
                q_des[i0 + 1] -= tilt[0]
        mc, sl = self.cmd.motor_cmd, self.table.motor
        mc.q[sl] = q_des
        mc.dq[sl] = dq_des
        mc.tau[sl] = tau
        mc.kp[sl] = self.kp
        mc.kd[sl] = self.kd
        self.diag = {"phase": ph.kind, "stance": ph.to, "t_in": self.t_in, "com_ref": c_ref, "com": c_meas,
                     "com_vel": v_meas, "zmp_ref": zmp_ref, "cop": cop, "e_xi": e_xi, "steps": self.steps,
                     "captures": self.captures,
                     "swing": None if swing_side is None else soles[swing_side][0], "swing_side": swing_side}
        return self.cmd

    # -- helpers -------------------------------------------------------------------------

    def _capture_due(self, ph: G.Phase) -> bool:
        thr = np.asarray(self.cfg.capture_dcm_m, float)
        if not (ph.kind == "stand" or (ph.kind == "ds" and ph.final)) or not np.all(thr > 0):
            return False
        el = G.rot(self._heading(ph)).T @ self.e_xi_filt
        return bool(np.any(np.abs(el) > thr))

    def _start_capture(self, ph: G.Phase) -> None:
        """Replace standing (or the last weight shift) by a quick shift onto the sole away from the DCM error; the
        gait's next phase is then a step of the other foot (``capture_dcm_m``)."""
        el = G.rot(self._heading(ph)).T @ self.e_xi_filt
        st = "right" if el[1] > 0 else "left"  # an error to the left: the left foot steps
        feet = {k: v.copy() for k, v in ph.feet.items()}
        z0 = ph.zmp_at(min(self.t_in, ph.dur)) if ph.kind == "ds" else ph.zmp0
        self.phase = G.Phase("ds", self.cfg.capture_shift_s, np.array(z0, float), feet[st][:2].copy(), to=st, feet=feet)
        self.t_in = 0.0
        self.captures += 1

    def _heading(self, ph: G.Phase) -> float:
        yl, yr = ph.feet["left"][2], ph.feet["right"][2]
        if ph.kind == "ss":
            a = float(np.clip(self.t_in / ph.dur, 0.0, 1.0))
            sw = G.OTHER[ph.to]
            y_sw = ph.swing_from[2] + a * G.wrap(ph.swing_to[2] - ph.swing_from[2])
            yl, yr = (y_sw, yr) if sw == "left" else (yl, y_sw)
        return yr + 0.5 * G.wrap(yl - yr)

    def _adjust_step(self, ph: G.Phase, e_xi_prev: np.ndarray, w: float) -> None:
        """Step adjustment: move the swing target by the DCM error it will have at touchdown.

        With ``step_adjust_predict`` the error is propagated over the time left, t_left, in the
        stance sole's frame with the ankle strategy as it acts: e_dot = omega (e - dp), dp =
        clip(k_cop e) to what the sole can take around the nominal ZMP (LIPM closed form per
        substep). While the CoP feedback is not saturated the error decays and the foot stays
        where planned; a push that saturates it grows the error, and the foot goes to catch
        it. Clipped to ``max_step_adjust_m`` and so that the feet keep at least ``MIN_FEET_APART_M`` apart
        sideways."""
        cfg = self.cfg
        t_left = max(ph.dur - self.t_in, 0.0) + 0.5 * cfg.gait.double_support_s
        st = ph.feet[ph.to]
        R = G.rot(st[2])
        e = np.asarray(e_xi_prev, float)
        if cfg.step_adjust_predict:
            el = R.T @ e
            half = cfg.cop_half_m
            n = 8
            h = t_left / n
            g = np.exp(w * h)
            for _ in range(n):
                dp = np.clip(cfg.k_cop * el, -half, half)
                el = dp + (el - dp) * g
            e = R @ el
        elif cfg.step_adjust_growth:
            e = e * np.exp(w * t_left)
        ne = np.linalg.norm(e)
        e = e * max(ne - cfg.step_adjust_deadband_m, 0.0) / max(ne, 1e-9)
        off = cfg.k_step * e
        n = np.linalg.norm(off)
        if n > cfg.max_step_adjust_m:
            off *= cfg.max_step_adjust_m / n
        self._set_swing_target(ph, off)

    def _adjust_step_dcm(self, ph: G.Phase) -> None:
        """Step adjustment on the DCM plan: the reference DCM moves by s delta when the next foothold moves by
        delta (``DcmPlan.landing_sensitivity``), so the error against the plan with the nominal foothold is
        e_nom = e + s R(turn) delta, and delta = k_step R(turn)^T e_nom / s (past a deadband) takes the fraction
        k_step of it into the step; the ankle keeps the rest. Behind the stance sole's forward axis ``k_step_back``
        and ``max_step_adjust_back_m`` replace k_step and the cap where set; over the gait's fast-walking speeds
        (``GaitParams.fast_share``) the gain behind fades to ``k_step_back_fast``."""
        cfg = self.cfg
        s = self.preview.landing_sensitivity(max(ph.dur - self.t_in, 0.0), cfg.gait.double_support_s)
        Rt = G.rot(self.turn)
        e_nom = self.e_xi_filt + s * (Rt @ self.swing_offset)
        # per axis of the stance sole (measured yaw = planned + turn): the ankle takes forward errors over +-7 cm of
        # sole, sideways over +-1.5 cm
        Rs = G.rot(ph.feet[ph.to][2] + self.turn)
        el = Rs.T @ e_nom
        db = np.asarray(cfg.step_adjust_deadband_xy_m, float)
        el = np.sign(el) * np.maximum(np.abs(el) - db, 0.0)
        back = el[0] < 0
        if back and cfg.k_step_back > 0:  # its own gain behind the plan (called only with k_step > 0) ...
            a = cfg.gait.fast_share(self.command)  # ... fading to k_step_back_fast over the fast-walking speeds
            kb = (1.0 - a) * cfg.k_step_back + a * (cfg.k_step_back_fast or cfg.k_step)
            el = np.array([kb / cfg.k_step * el[0], el[1]])
        if cfg.k_step_across > 0:
            el = np.array([el[0], cfg.k_step_across / cfg.k_step * el[1]])
        off = cfg.k_step * (Rt.T @ (Rs @ el)) / max(s, 1e-3)
        asked = off.copy()
        cap = cfg.max_step_adjust_back_m if back and cfg.max_step_adjust_back_m > 0 else cfg.max_step_adjust_m
        n = float(np.linalg.norm(off))
        if n > cap:
            off *= cap / n
        if cfg.step_adjust_max_reach_m > 0:
            off *= self._reach_share(ph, off)
        if cfg.step_adjust_rate_m_s > 0:
            dv = off - self.swing_offset
            lim = cfg.step_adjust_rate_m_s * self.dt
            n = float(np.linalg.norm(dv))
            if n > lim:
                off = self.swing_offset + dv * (lim / n)
        self._set_swing_target(ph, off)
        if cfg.step_timing:
            self._land_sooner(ph, asked, self.swing_offset)

    def _reach_share(self, ph: G.Phase, off: np.ndarray) -> float:
        """The share t in [0, 1] of ``off`` that keeps the landing within ``step_adjust_max_reach_m`` of the stance
        sole along it and ``step_adjust_max_reach_across_m`` across it (an ellipse in the sole's frame, grown to
        hold the nominal landing if that lies outside): |S (d + t off)| = r with S scaling the across axis."""
        cfg = self.cfg
        st = ph.feet[ph.to]
        R = G.rot(st[2])
        rx = cfg.step_adjust_max_reach_m
        ry = cfg.step_adjust_max_reach_across_m or rx
        S = np.array([1.0, rx / ry])
        d = S * (R.T @ (self.swing_nominal[:2] - st[:2]))
        o = S * (R.T @ off)
        r = max(rx, float(np.linalg.norm(d)))
        a, b, c = o @ o, 2 * d @ o, d @ d - r * r
        if a > 1e-12 and a + b + c > 0:
            return float(max((-b + np.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a), 0.0))
        return 1.0

    def _land_sooner(self, ph: G.Phase, asked: np.ndarray, allowed: np.ndarray) -> None:
        """Step timing (``step_timing``): shorten the rest of the swing by ln(|asked| / |allowed|) / omega against
        the nominal schedule (the duration the swing was planned with) when the landing could not go where the DCM
        error asks, and the commanded speed is at most ``step_timing_max_speed_m_s`` (where set). Time-warped: the
        phase clock and the swing's duration scale together, so the swing's progress t_in / dur stays and the rest
        runs faster."""
        cfg = self.cfg
        if float(np.linalg.norm(asked - allowed)) < cfg.step_timing_deficit_m:
            return
        if 0 < cfg.step_timing_max_speed_m_s < float(np.hypot(*self.command[:2])):
            return
        w = omega(cfg.com_height_m)
        ratio = float(np.linalg.norm(asked)) / max(float(np.linalg.norm(allowed)), 0.02)
        progress = self.t_in / ph.dur
        left_nominal = (1.0 - progress) * ph.planned_dur
        left_now = ph.dur - self.t_in
        floor = max(cfg.min_swing_left_s, (1.0 - progress) * cfg.min_swing_s)
        want = max(left_nominal - np.log(max(ratio, 1.0)) / w, floor)
        if want < left_now - 1e-6:
            k = want / left_now
            ph.dur *= k
            self.t_in *= k

    def _set_swing_target(self, ph: G.Phase, off: np.ndarray) -> None:
        """The swing target at the nominal one plus ``off``, the feet kept ``MIN_FEET_APART_M`` apart sideways."""
        st = ph.feet[ph.to]
        R = G.rot(st[2])
        target = self.swing_nominal.copy()
        target[:2] += off
        rel = R.T @ (target[:2] - st[:2])
        sgn = G.SIGN[G.OTHER[ph.to]]
        rel[1] = sgn * max(sgn * rel[1], MIN_FEET_APART_M)
        target[:2] = st[:2] + R @ rel
        ph.swing_to = target
        self.swing_offset = target[:2] - self.swing_nominal[:2]

    def _load_share(self, ph: G.Phase, cop) -> dict:
        if ph.kind == "ss":
            return {ph.to: 1.0, G.OTHER[ph.to]: 0.0}
        pl, _ = self._sole_pose("left")
        pr, _ = self._sole_pose("right")
        dlr = pl - pr
        t = float(np.clip((np.asarray(cop) - pr) @ dlr / max(dlr @ dlr, 1e-9), 0.0, 1.0))
        return {"left": t, "right": 1.0 - t}

    def _sole_pose(self, side: str):
        p = self.odometry.sole_world(side)
        return p[:2], _yaw(self.d.oMf[self.sole[side]].rotation)

    def _clip_to_sole(self, p, side) -> np.ndarray:
        center, yaw = self._sole_pose(side)
        R = G.rot(yaw)
        rel = R.T @ (np.asarray(p) - center)
        half = self.cfg.cop_half_m
        rel = np.clip(rel, -half, half)
        cut = self.cfg.cop_corner_cut * (1.0 - self.cfg.gait.fast_share(self.command))  # faded out at speed
        if cut > 0:
            u = np.abs(rel) / half
            over = u.sum() - (2.0 - cut)
            if over > 0:  # both axes give up the same share of their half size (the patch's aspect kept; over <=
                rel = np.sign(rel) * (u - 0.5 * over) * half  # u - 1 + cut, so u - over / 2 >= 0)
        return center + R @ rel

    def _split(self, cop, force):
        """Two-sole contacts: the load split by where the CoP lies between the soles."""
        pl, _ = self._sole_pose("left")
        pr, _ = self._sole_pose("right")
        dlr = pl - pr
        t = float(np.clip((cop - pr) @ dlr / max(dlr @ dlr, 1e-9), 0.0, 1.0))
        offset = cop - (pr + t * dlr)
        out = []
        for s, a in (("left", t), ("right", 1.0 - t)):
            if a > 1e-6:
                p0, _ = self._sole_pose(s)
                out.append((self.sole[s], a * force, self._clip_to_sole(p0 + offset, s)))
        return out
