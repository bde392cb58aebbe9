"""Whole-body pre-grasp IK on the G1 with mink (QP solved by daqp).

Each iteration solves one differential-IK QP at ``dt_s`` and integrates it, so the sequence of
iterates is itself a joint path that respects joint position and velocity limits and keeps
the hand and arm clear of the table, the objects and the robot's own body at every step
(mink's velocity-damper collision limits). Tasks and constraints:

- both soles fixed where they stand: hard equality constraints (``body="arms_and_waist"``: the pelvis and legs
  too, and only the palm and posture tasks remain: the robot's own controller balances);
- palm frame to the target pose (position, and the palm's approach direction and roll);
- centre of mass (horizontal) over the centre of the support polygon;
- pelvis and torso orientation near upright; posture regularisation toward standing.

Convergence to tolerance gives ``reachable=True``. Otherwise (the error stalls, iterations run
out, or the next step would take the CoM out of the support polygon) the result says
``reachable=False`` with a reason and the closest feasible configuration found (limits,
collisions and balance all respected); the caller decides what to do with it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mink
import mujoco
import numpy as np

from models.config import Annotated, Literal, NonNegative, Positive, Range
from models.g1 import constants as C

SELF_COLLISION_BODIES = ("pelvis", "torso_link", "left_hip_roll_link", "right_hip_roll_link",
                         "left_hip_yaw_link", "right_hip_yaw_link", "left_knee_link", "right_knee_link")


@dataclass
class IkConfig:
    """Tunable through ``--set ik.<field>=value``. Costs are QP weights (unitless)."""

    solver: Literal["daqp"] = "daqp"  # the QP solver (qpsolvers) mink calls; the one installed and tested
    dt_s: Positive = 0.02  # one iteration = this much path time
    max_iters: Annotated[int, Range(lo=1)] = 600
    freeze_other_arm: bool = True  # the free arm holds its posture (hard constraint)
    # "whole": legs and pelvis move too; "arms_and_waist": the pelvis and legs are frozen where they are, for a robot
    # whose own controller owns the legs (rt/arm_sdk): only the waist and the arms reach
    body: Literal["whole", "arms_and_waist"] = "whole"
    hand_position_cost: NonNegative = 10.0
    hand_orientation_cost: NonNegative = 3.0
    com_cost: NonNegative = 20.0
    pelvis_orientation_cost: NonNegative = 0.1
    torso_orientation_cost: NonNegative = 0.5
    posture_cost: NonNegative = 0.02
    damping: NonNegative = 1e-3
    leg_velocity_rad_s: Positive = 0.3
    waist_velocity_rad_s: Positive = 0.3
    arm_velocity_rad_s: Positive = 0.3
    base_linear_velocity_m_s: Positive = 0.1  # pelvis, in the base frame
    base_angular_velocity_rad_s: Positive = 0.3
    min_clearance_m: NonNegative = 0.05  # keep the arm this far from the table and objects ...
    final_clearance_m: NonNegative = 0.015  # ... except on the last, straight approach
    approach_back_m: NonNegative = 0.06  # approach waypoint: this far back along the approach axis
    approach_up_m: float = 0.04  # ... and this far above the pre-grasp pose
    self_clearance_m: NonNegative = 0.02  # ... and this far from the robot's own body
    detection_distance_m: Positive = 0.15
    pos_tol_m: Positive = 0.004
    ori_tol_rad: Positive = 0.04
    support_margin_m: NonNegative = 0.02
    stall_iters: Annotated[int, Range(lo=1)] = 40


@dataclass
class IkResult:
    """Outcome of a pre-grasp solve. Poses are in the world frame."""

    reachable: bool
    reason: str  # "converged" | "stalled" | "max_iters" | "com_outside_support"
    qpos: np.ndarray  # (nq,) final (closest feasible) configuration, MuJoCo order
    path: np.ndarray  # (T, nq) iterates, one per dt_s
    dt_s: float
    hand_pos_world: np.ndarray  # (3,) palm position at qpos
    hand_rot_world: np.ndarray  # (3, 3)
    pos_error_m: float
    ori_error_rad: float
    com_world: np.ndarray  # (3,)
    iterations: int
    solve_time_s: float = 0.0
    per_iter_ms: float = 0.0
    notes: list[str] = field(default_factory=list)
    # the final pose's CoM, horizontally, inside the support polygon as the IK bounds it [m] (>= support_margin_m),
    # and its torso's tilt from upright [rad]
    com_margin_m: float = float("nan")
    torso_tilt_rad: float = float("nan")


def rotation_error_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the relative rotation R_a^T R_b [rad]."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, (R_a.T @ R_b).reshape(-1))
    return float(2 * np.arctan2(np.linalg.norm(q[1:]), abs(q[0])))


class PreGraspIK:
    """Whole-body IK on a planning model (the G1 plus the scene with objects static)."""

    def __init__(self, model: mujoco.MjModel, hand: str, config: IkConfig | None = None,
                 obstacle_geoms: list[int] | None = None):
        if hand not in ("left", "right"):
            raise ValueError(f"hand must be 'left' or 'right', got {hand!r}")
        self.cfg = cfg = config or IkConfig()
        self.model = model
        self.hand = hand
        self.palm_site = C.PALM_SITES[hand]
        self.configuration = mink.Configuration(model)
        self.hand_task = mink.FrameTask(self.palm_site, "site", cfg.hand_position_cost, cfg.hand_orientation_cost)
        self.com_task = mink.ComTask(cost=[cfg.com_cost, cfg.com_cost, 0.0])
        self.pelvis_task = mink.FrameTask("pelvis", "body", 0.0, cfg.pelvis_orientation_cost)
        self.torso_task = mink.FrameTask("torso_link", "body", 0.0, cfg.torso_orientation_cost)
        self.posture_task = mink.PostureTask(model, cost=cfg.posture_cost)
        self.feet = [mink.FrameTask(C.FOOT_SITES[s], "site", 1.0, 1.0) for s in ("left", "right")]
        self.constraints: list = list(self.feet)
        frozen = []
        if cfg.freeze_other_arm:
            other = C.LEFT_ARM_JOINTS if hand == "right" else C.RIGHT_ARM_JOINTS
            frozen += [int(model.joint(n).dofadr[0]) for n in other]
        if cfg.body == "arms_and_waist":
            base = next(j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE)
            frozen += list(range(int(model.jnt_dofadr[base]), int(model.jnt_dofadr[base]) + 6))
            frozen += [int(model.joint(n).dofadr[0]) for n in C.LEG_JOINTS]
        if frozen:
            self.constraints.append(mink.DofFreezingTask(model, dof_indices=frozen))
        vel = {}
        for name in C.LEG_JOINTS:
            vel[name] = cfg.leg_velocity_rad_s
        for name in C.WAIST_JOINTS:
            vel[name] = cfg.waist_velocity_rad_s
        for name in C.ARM_JOINTS:
            vel[name] = cfg.arm_velocity_rad_s
        arm = [g for s in ("left", "right") for g in _arm_geoms(model, s)]
        own = [g for b in SELF_COLLISION_BODIES for g in _body_geoms(model, b)]
        self.limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, vel),
            mink.FreeJointVelocityLimit(model, max_linear_velocity=cfg.base_linear_velocity_m_s,
                                        max_angular_velocity=cfg.base_angular_velocity_rad_s),
            mink.CollisionAvoidanceLimit(model, [(arm, own)], minimum_distance_from_collisions=cfg.self_clearance_m,
                                         collision_detection_distance=cfg.detection_distance_m),
        ]
        self.limits_near = list(self.limits)
        if obstacle_geoms:
            pair = [(arm, list(obstacle_geoms))]
            self.limits.append(mink.CollisionAvoidanceLimit(
                model, pair, minimum_distance_from_collisions=cfg.min_clearance_m,
                collision_detection_distance=cfg.detection_distance_m))
            self.limits_near.append(mink.CollisionAvoidanceLimit(
                model, pair, minimum_distance_from_collisions=cfg.final_clearance_m,
                collision_detection_distance=cfg.detection_distance_m))

    def solve(self, qpos0: np.ndarray, p_target_world: np.ndarray, R_target_world: np.ndarray,
              q_posture: np.ndarray | None = None) -> IkResult:
        """Solve from ``qpos0`` (the robot's current configuration) toward the palm target.

        Two phases: to an approach waypoint (back along the palm's approach axis, i.e. its y
        axis, and up) keeping ``min_clearance_m`` from obstacles, then straight on to the
        target keeping ``final_clearance_m``. The returned path is both phases joined.
        """
        import time

        cfg = self.cfg
        conf = self.configuration
        conf.update(np.asarray(qpos0, dtype=float))
        for ft in self.feet:
            ft.set_target_from_configuration(conf)
        self.posture_task.set_target(np.asarray(q_posture if q_posture is not None else qpos0, dtype=float))
        yaw = _yaw_of(conf.get_transform_frame_to_world("pelvis", "body").rotation().as_matrix())
        upright = mink.SE3.from_rotation_and_translation(mink.SO3.from_rpy_radians(0.0, 0.0, yaw), np.zeros(3))
        self.pelvis_task.set_target(upright)
        self.torso_task.set_target(upright)
        support = self._support_center(conf)
        self.com_task.set_target(np.array([support[0], support[1], 0.0]))
        p_target_world = np.asarray(p_target_world, float)
        path = [conf.q.copy()]
        t0 = time.perf_counter()
        iters = 0
        notes = []
        if cfg.approach_back_m > 0 or cfg.approach_up_m > 0:
            p_way = p_target_world - cfg.approach_back_m * R_target_world[:, 1] + np.array([0, 0, cfg.approach_up_m])
            reason, n = self._run(p_way, R_target_world, self.limits, path, cfg.max_iters // 2,
                                  max(2 * cfg.pos_tol_m, 0.01), max(2 * cfg.ori_tol_rad, 0.08))
            iters += n
            if reason != "converged":
                notes.append(f"approach waypoint not reached ({reason}); continued to the target from there")
        reason, n = self._run(p_target_world, R_target_world, self.limits_near, path, cfg.max_iters - iters,
                              cfg.pos_tol_m, cfg.ori_tol_rad)
        iters += n
        dt = time.perf_counter() - t0
        pe, oe = self._errors(conf, p_target_world, R_target_world)
        com = conf.data.subtree_com[1].copy()
        reachable = reason == "converged"
        if reason == "com_outside_support":
            notes.append("the CoM would leave the support polygon: stopped at the last balanced pose")
        T = conf.get_transform_frame_to_world(self.palm_site, "site")
        torso_z = conf.get_transform_frame_to_world("torso_link", "body").rotation().as_matrix()[:, 2]
        return IkResult(reachable, reason, conf.q.copy(), np.array(path), cfg.dt_s,
                        T.translation().copy(), T.rotation().as_matrix().copy(), pe, oe, com, iters, dt,
                        1e3 * dt / max(iters, 1), notes, self._com_margin(conf, com),
                        float(np.arccos(np.clip(torso_z[2], -1.0, 1.0))))

    def _run(self, p_t, R_t, limits, path, max_iters, pos_tol, ori_tol) -> tuple[str, int]:
        """Iterate the QP toward one palm target; append iterates to ``path``."""
        cfg, conf = self.cfg, self.configuration
        self.hand_task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R_t), p_t))
        tasks = [self.hand_task, self.com_task, self.pelvis_task, self.torso_task, self.posture_task]
        if cfg.body == "arms_and_waist":  # the robot's own controller balances: no CoM or upright-torso pull
            tasks = [self.hand_task, self.posture_task]
        best, since_best = np.inf, 0
        for it in range(1, max(max_iters, 1) + 1):
            v = mink.solve_ik(conf, tasks, cfg.dt_s, cfg.solver, damping=cfg.damping,
                              limits=limits, constraints=self.constraints)
            q_prev = conf.q.copy()
            conf.integrate_inplace(v, cfg.dt_s)
            if not self._com_in_support(conf, conf.data.subtree_com[1]):
                conf.update(q_prev)  # a pose the robot cannot stand in is not feasible: stop before it
                return "com_outside_support", it
            path.append(conf.q.copy())
            pe, oe = self._errors(conf, p_t, R_t)
            if pe <= pos_tol and oe <= ori_tol:
                return "converged", it
            score = pe + 0.1 * oe
            if score < best - 1e-5:
                best, since_best = score, 0
            else:
                since_best += 1
                if since_best >= cfg.stall_iters:
                    return "stalled", it
        return "max_iters", max(max_iters, 1)

    # -- helpers -------------------------------------------------------------------------

    def _errors(self, conf, p_t, R_t) -> tuple[float, float]:
        T = conf.get_transform_frame_to_world(self.palm_site, "site")
        return float(np.linalg.norm(T.translation() - p_t)), rotation_error_rad(R_t, T.rotation().as_matrix())

    def _soles(self, conf):
        out = []
        for s in ("left", "right"):
            T = conf.get_transform_frame_to_world(C.FOOT_SITES[s], "site")
            out.append((T.translation(), T.rotation().as_matrix()))
        return out

    def _support_center(self, conf) -> np.ndarray:
        c = [p + R @ np.array(C.SOLE_CENTER_M) for p, R in self._soles(conf)]
        return 0.5 * (c[0] + c[1])

    def _com_in_support(self, conf, com) -> bool:
        return self._com_margin(conf, com) >= self.cfg.support_margin_m

    def _com_margin(self, conf, com) -> float:
        """How far inside the support the CoM is [m] (negative: outside): along each sole within its length, and
        across between the soles' outer edges."""
        locals_ = [R.T @ (com - p) for p, R in self._soles(conf)]
        x = min(min(lc[0] - C.SOLE_X_RANGE_M[0], C.SOLE_X_RANGE_M[1] - lc[0]) for lc in locals_)
        ys = [lc[1] for lc in locals_]
        return float(min(x, C.SOLE_Y_HALF_M - min(ys), max(ys) + C.SOLE_Y_HALF_M))


def _yaw_of(R: np.ndarray) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


def _body_geoms(model: mujoco.MjModel, body: str) -> list[int]:
    b = model.body(body).id
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] == b and
            (model.geom_contype[g] or model.geom_conaffinity[g])]


def _arm_geoms(model: mujoco.MjModel, side: str) -> list[int]:
    out = []
    for p in ("elbow", "wrist_roll", "wrist_pitch", "wrist_yaw"):
        out += _body_geoms(model, f"{side}_{p}_link")
    return out
