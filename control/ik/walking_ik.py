"""Whole-body IK for walking (mink + daqp): a kinematic reference robot, integrated one QP
step per control tick (FrJoCo's scheme), that follows the planned CoM and feet.

The reference configuration q_ref is *not* reset to the measured state: it is the
kinematic plan (CoM over the LIPM trajectory, stance feet planted on their footsteps, swing
foot on its trajectory, pelvis and torso upright at the walking heading, arms and waist at
their posture). Its joint angles and rates go to the motor PD as targets; balance feedback
on the measured state acts through the feed-forward torques' centre of pressure and the
footstep plan (``control.locomotion.walking``). Each tick is one linearised step, so the
reference lags its targets by at most second-order terms.
"""

from __future__ import annotations

from ctypes import c_int
from dataclasses import dataclass

import daqp
import mink
import mujoco
import numpy as np
import qpsolvers

from models.config import Annotated, Literal, NonNegative, Range
from models.g1 import constants as C


@dataclass
class WalkingIkConfig:
    com_cost: NonNegative = 200.0
    foot_position_cost: NonNegative = 100.0
    foot_orientation_cost: NonNegative = 30.0
    pelvis_orientation_cost: NonNegative = 100.0
    torso_orientation_cost: NonNegative = 50.0
    posture_cost: NonNegative = 1.0  # waist and arms
    # Vertical angular momentum (resolved momentum control, Kajita et al. 2003, the z row only): the joints' motion
    # should carry no angular momentum about the vertical through the CoM, so the arms (and the waist, with a low
    # torso_yaw_cost) swing against the swing leg and the stance sole needs less friction torque, whose yaw slip
    # limits the walking speed. Without step adjustment it loses sideways pushes (docs/walking.md). 0: off
    angmom_cost: NonNegative = 150.0
    torso_yaw_cost: NonNegative = 5.0  # the torso's heading (low: the waist yaw swings with the arms; 50 without the task)
    # only the arms and waist cancel: the legs' momentum (from the last IK step) is the task's error and the legs'
    # columns are out of its Jacobian, so the momentum task cannot bend the legs' motion
    angmom_arms_only: bool = False
    leg_posture_cost: NonNegative = 0.01  # a weak pull toward the standing legs (knee bend)
    damping: NonNegative = 1e-6
    # the QP solved every this many control ticks, toward the targets where they will be by the next solve; the
    # reference moves on along the solved velocity in between (1: every tick, toward the tick's own targets). The
    # weak pulls (posture, leg posture, torso yaw) correct a share of their error per solve that goes with their
    # cost squared: their costs are scaled by sqrt(period_ticks) so that they pull as fast per second
    period_ticks: Annotated[int, Range(lo=1, hi=10)] = 3
    solver: Literal["daqp"] = "daqp"  # the QP solver (DAQP, called with the arrays qpsolvers would pass it)


class VerticalMomentumTask(mink.Task):
    """The joints' contribution to the whole body's angular momentum about the vertical through its CoM, driven to
    zero. J is row z of MuJoCo's angular momentum matrix (``mj_angmomMat``, about the root body's subtree CoM),
    with the floating base's columns zeroed: the whole body turning with its base is not penalised, only the limbs
    moving relative to it. A velocity-level task (J dq = 0): the error is zero."""

    def __init__(self, model: mujoco.MjModel, cost: float, root_body: str = "pelvis",
                 fixed_dofs: np.ndarray | None = None):
        if not cost >= 0.0:
            raise ValueError(f"walking.ik.angmom_cost: must be >= 0 (0: off), got {cost!r}")
        super().__init__(cost=np.array([float(cost)]), gain=1.0)
        self._root = model.body(root_body).id
        self._H = np.zeros((3, model.nv))
        self.fixed = np.zeros(model.nv, bool) if fixed_dofs is None else np.asarray(fixed_dofs, bool)
        self.v_fixed = np.zeros(model.nv)  # the fixed dofs' rates this step (their momentum is the error)
        self.dt = 0.0
        self._version = None  # the configuration's version ``_H`` was computed at (``PreparedConfiguration``)

    def _momentum_matrix(self, configuration) -> np.ndarray:
        version = getattr(configuration, "version", None)
        if version is None or version != self._version:
            mujoco.mj_angmomMat(configuration.model, configuration.data, self._H, self._root)
            self._version = version
        return self._H

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        if not self.fixed.any():
            return np.zeros(1)
        h = self._momentum_matrix(configuration)[2]  # the fixed dofs are joints, never the floating base's
        return np.array([float(h[self.fixed] @ self.v_fixed[self.fixed]) * self.dt])

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        J = self._momentum_matrix(configuration)[2:3].copy()
        J[:, :6] = 0.0
        J[:, self.fixed] = 0.0
        return J


class PreparedConfiguration(mink.Configuration):
    """mink's configuration that keeps each frame's Jacobian and pose from their first use until it next moves
    (``version`` counts the moves). The walking IK computes what depends on the configuration alone on the tick
    before a solve (``WalkingIK.prepare``), where the reference already is where the solve starts, so that the
    solve's tick computes only what depends on its targets; the numbers are the same either way."""

    def __init__(self, model: mujoco.MjModel):
        self.version = 0
        self._jac: dict = {}
        self._pose: dict = {}
        super().__init__(model)

    def update(self, q: np.ndarray | None = None) -> None:
        super().update(q)
        self.version += 1
        self._jac.clear()
        self._pose.clear()

    def get_frame_jacobian(self, frame_name, frame_type: str) -> np.ndarray:
        jac = self._jac.get((frame_name, frame_type))
        if jac is None:
            jac = self._jac[frame_name, frame_type] = super().get_frame_jacobian(frame_name, frame_type)
        return jac

    def _get_transform_frame_to_world_wxyz_xyz(self, frame_name, frame_type: str) -> np.ndarray:
        pose = self._pose.get((frame_name, frame_type))
        if pose is None:
            pose = self._pose[frame_name, frame_type] = super()._get_transform_frame_to_world_wxyz_xyz(
                frame_name, frame_type)
        return pose


class _PreparedComTask(mink.ComTask):
    """``mink.ComTask`` whose Jacobian (the configuration's alone) is kept per configuration version."""

    def __init__(self, cost: float):
        super().__init__(cost=cost)
        self._version, self._J = None, None

    def compute_jacobian(self, configuration: PreparedConfiguration) -> np.ndarray:
        if configuration.version != self._version:
            self._J, self._version = super().compute_jacobian(configuration), configuration.version
        return self._J


class _PreparedConfigurationLimit(mink.ConfigurationLimit):
    """``mink.ConfigurationLimit`` whose inequalities (the configuration's alone) are kept per configuration
    version. Without ball joints (the G1 has none) its matrix is the same every time, [P; -P] of the limited joints:
    it is built once and only the bounds are computed per version, as mink computes them."""

    def __init__(self, model: mujoco.MjModel):
        super().__init__(model)
        self._version, self._constraint = None, None
        self._G = None
        if self.projection_matrix is not None and len(self._ball_qposadr) == 0:
            self._G = np.vstack([self.projection_matrix, -self.projection_matrix])

    def compute_qp_inequalities(self, configuration: PreparedConfiguration, dt: float):
        if configuration.version != self._version:
            self._constraint = (super().compute_qp_inequalities(configuration, dt) if self._G is None
                                else mink.Constraint(G=self._G, h=self._bounds(configuration.q)))
            self._version = configuration.version
        return self._constraint

    def _bounds(self, q: np.ndarray) -> np.ndarray:
        """mink's h: [gain (q_max - q), gain (q - q_min)] of the limited joints, on the tangent space."""
        nv = self.model.nv
        delta_q_max, delta_q_min = np.empty(nv), np.empty(nv)
        mujoco.mj_differentiatePos(m=self.model, qvel=delta_q_max, dt=1.0, qpos1=q, qpos2=self.upper)
        mujoco.mj_differentiatePos(m=self.model, qvel=delta_q_min, dt=1.0, qpos1=self.lower, qpos2=q)
        return np.hstack([self.gain * delta_q_max[self.indices], self.gain * delta_q_min[self.indices]])


def _yaw_so3(yaw: float) -> mink.SO3:
    return mink.SO3.from_z_radians(yaw)  # from_rpy_radians(0, 0, yaw), without its two identity products


class WalkingIK:
    def __init__(self, model: mujoco.MjModel, cfg: WalkingIkConfig | None = None):
        self.cfg = cfg = cfg or WalkingIkConfig()
        self.model = model
        self.conf = PreparedConfiguration(model)
        self.com = _PreparedComTask(cost=cfg.com_cost)
        self.foot = {s: mink.FrameTask(C.FOOT_SITES[s], "site", cfg.foot_position_cost, cfg.foot_orientation_cost)
                     for s in ("left", "right")}
        self.pelvis = mink.FrameTask("pelvis", "body", 0.0, cfg.pelvis_orientation_cost)
        weak = np.sqrt(cfg.period_ticks)  # the weak pulls' cost scale for the solve's period
        self.torso = mink.FrameTask("torso_link", "body", 0.0,
                                    [cfg.torso_orientation_cost] * 2 + [cfg.torso_yaw_cost * weak])
        self.angmom = None
        if cfg.angmom_cost > 0:
            legs = np.zeros(model.nv, bool)
            for name in C.LEG_JOINTS:
                legs[model.joint(name).dofadr[0]] = True
            self.angmom = VerticalMomentumTask(model, cfg.angmom_cost, fixed_dofs=legs if cfg.angmom_arms_only else None)
        cost = np.full(model.nv, cfg.posture_cost)
        cost[:6] = 0.0
        for name in C.LEG_JOINTS:
            cost[model.joint(name).dofadr[0]] = cfg.leg_posture_cost
        self.posture = mink.PostureTask(model, cost=cost * weak)
        self.limits = [_PreparedConfigurationLimit(model)]
        self._sole_offset = np.array(C.SOLE_CENTER_M)
        self.v = np.zeros(model.nv)
        self._target_keys: dict = {}  # each frame task's last target inputs: a planted foot's is rebuilt only as it moves

    def _set(self, name: str, key: tuple, targets: list, make) -> None:
        if self._target_keys.get(name) != key:
            self._target_keys[name] = key
            target = make()
            for task in targets:
                task.set_target(target)

    def reset(self, qpos: np.ndarray, posture: np.ndarray | None = None) -> None:
        self.conf.update(np.asarray(qpos, float))
        self._target_keys = {}
        self.posture.set_target(np.asarray(qpos if posture is None else posture, float))
        self.v = np.zeros(self.model.nv)

    def set_posture(self, qpos: np.ndarray) -> None:
        self.posture.set_target(np.asarray(qpos, float))

    def ankle_target(self, sole_pos: np.ndarray, yaw: float) -> mink.SE3:
        """Ankle-roll site pose for a flat sole with centre ``sole_pos`` (3,) and heading ``yaw``."""
        R = _yaw_so3(yaw)
        p = np.asarray(sole_pos, float) - R.as_matrix() @ self._sole_offset
        return mink.SE3.from_rotation_and_translation(R, p)

    def com_position(self) -> np.ndarray:
        return self.conf.data.subtree_com[1].copy()

    def pelvis_rotation(self) -> np.ndarray:
        """The reference pelvis's rotation matrix, as ``conf.get_transform_frame_to_world("pelvis", "body")`` gives it
        (its quaternion's matrix), without building the SE3."""
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, self.conf._get_transform_frame_to_world_wxyz_xyz("pelvis", "body")[:4])
        return mat.reshape(3, 3)

    def site_pos(self, side: str) -> np.ndarray:
        return self.conf.data.site(C.FOOT_SITES[side]).xpos.copy()

    def step(self, dt: float, com_target: np.ndarray, soles: dict, heading: float) -> tuple[np.ndarray, np.ndarray]:
        """One IK step. ``soles``: side -> (sole centre (3,), yaw). Returns (q_ref, v_ref) MuJoCo order."""
        self.solve(dt, com_target, soles, heading)
        return self.advance(dt)

    def advance(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The reference ``dt`` further along the last solved velocity. Returns (q_ref, v_ref) MuJoCo order."""
        self.conf.integrate_inplace(self.v, dt)
        return self.conf.q.copy(), self.v.copy()

    def prepare(self) -> None:
        """Compute the next solve's terms that depend on the reference configuration alone (frame Jacobians and
        poses, the CoM's and the momentum's Jacobians, the joint limits) now; the solve reuses them while the
        reference stays where it is."""
        c = self.conf
        for task in (self.foot["left"], self.foot["right"], self.pelvis, self.torso):
            c.get_frame_jacobian(task.frame_name, task.frame_type)
            c._get_transform_frame_to_world_wxyz_xyz(task.frame_name, task.frame_type)
        self.com.compute_jacobian(c)
        if self.angmom is not None:
            self.angmom._momentum_matrix(c)
        for limit in self.limits:
            limit.compute_qp_inequalities(c, 0.0)

    def solve(self, dt: float, com_target: np.ndarray, soles: dict, heading: float) -> None:
        """The velocity that brings the reference onto the targets in ``dt`` (one QP step), kept in ``v``."""
        self.com.set_target(np.asarray(com_target, float))
        for s, (p, yaw) in soles.items():
            self._set(s, (p[0], p[1], p[2], yaw), [self.foot[s]], lambda p=p, yaw=yaw: self.ankle_target(p, yaw))
        self._set("up", (heading,), [self.pelvis, self.torso],
                  lambda: mink.SE3.from_rotation_and_translation(_yaw_so3(heading), np.zeros(3)))
        tasks = [self.com, self.foot["left"], self.foot["right"], self.pelvis, self.torso, self.posture]
        if self.angmom is not None:
            self.angmom.v_fixed, self.angmom.dt = self.v, dt
            tasks.append(self.angmom)
        # mink.solve_ik without its configuration-limit check, which only warns: the QP keeps the limits
        problem = mink.build_ik(self.conf, tasks, dt, self.cfg.damping, self.limits)
        self.v = _solve_daqp(problem) / dt


def _solve_daqp(problem: qpsolvers.Problem) -> np.ndarray:
    """qpsolvers' DAQP call for an objective with inequalities only (what ``build_ik`` builds here): the same arrays
    to ``daqp.solve``, without qpsolvers' per-call bookkeeping (a tenth of the walker's solve tick)."""
    if problem.A is not None or problem.lb is not None or problem.ub is not None:
        raise ValueError("walking IK: the QP has equalities or bounds; only inequalities are passed to DAQP")
    G = np.zeros((0, problem.q.size)) if problem.G is None else problem.G
    h = np.zeros(0) if problem.h is None else problem.h
    # fresh lower bounds and senses every call, as qpsolvers passes them (DAQP takes them as writable buffers)
    x, _, exitflag, _ = daqp.solve(problem.P, problem.q, G, h, np.full(h.size, -1e30), np.zeros(h.size, c_int))
    if exitflag <= 0:
        raise mink.NoSolutionFound("daqp")
    return x
