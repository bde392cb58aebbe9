"""Whole-body IK for walking (mink + daqp), one QP per control tick from the measured state.

Starting each tick from the estimated configuration, one QP gives the joint correction that
keeps the stance sole(s) where they are (hard constraints), brings the swing sole to its
trajectory point, the pelvis to its height and orientation, the torso upright, and the arms
and waist to their posture. q_des = q_measured + dq goes to the motor PD. The pelvis has no
horizontal goal (its horizontal target is where it is now): the CoM's horizontal motion is
left to the centre-of-pressure control (DCM), so the joint PD does not fight the
inverted-pendulum dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from models.g1 import constants as C


@dataclass
class WalkingIkConfig:
    swing_position_cost: float = 10.0
    swing_orientation_cost: float = 3.0
    pelvis_height_cost: float = 5.0
    pelvis_xy_cost: float = 1.0  # holds the pelvis where it is horizontally (target = measured)
    pelvis_orientation_cost: float = 3.0
    torso_orientation_cost: float = 1.0
    posture_cost: float = 0.05
    damping: float = 1e-3
    solver: str = "daqp"


def _yaw_quat(yaw: float) -> mink.SO3:
    return mink.SO3.from_rpy_radians(0.0, 0.0, yaw)


class WalkingIK:
    def __init__(self, model: mujoco.MjModel, cfg: WalkingIkConfig | None = None):
        self.cfg = cfg = cfg or WalkingIkConfig()
        self.model = model
        self.conf = mink.Configuration(model)
        self.foot = {s: mink.FrameTask(C.FOOT_SITES[s], "site", 1.0, 1.0) for s in ("left", "right")}
        self.swing = {s: mink.FrameTask(C.FOOT_SITES[s], "site", cfg.swing_position_cost, cfg.swing_orientation_cost)
                      for s in ("left", "right")}
        self.pelvis = mink.FrameTask("pelvis", "body", [cfg.pelvis_xy_cost, cfg.pelvis_xy_cost, cfg.pelvis_height_cost],
                                     cfg.pelvis_orientation_cost)
        self.torso = mink.FrameTask("torso_link", "body", 0.0, cfg.torso_orientation_cost)
        cost = np.full(model.nv, cfg.posture_cost)
        cost[:6] = 0.0  # the base is not a posture
        for name in C.LEG_JOINTS:  # the legs follow the feet and the pelvis, not a posture
            cost[model.joint(name).dofadr[0]] = 0.0
        self.posture = mink.PostureTask(model, cost=cost)
        self.limits = [mink.ConfigurationLimit(model)]
        self._sole_offset = np.array(C.SOLE_CENTER_M)

    def set_posture(self, qpos: np.ndarray) -> None:
        self.posture.set_target(np.asarray(qpos, float))

    def ankle_target(self, sole_pos: np.ndarray, yaw: float) -> mink.SE3:
        """Ankle-roll site pose for a flat sole with centre ``sole_pos`` and heading ``yaw``."""
        R = _yaw_quat(yaw)
        p = np.asarray(sole_pos) - R.as_matrix() @ self._sole_offset
        return mink.SE3.from_rotation_and_translation(R, p)

    def solve(self, qpos: np.ndarray, stance: tuple[str, ...], swing_side: str | None,
              swing_sole_pos: np.ndarray | None, swing_yaw: float, pelvis_z: float, pelvis_yaw: float) -> np.ndarray:
        """Joint targets (MuJoCo qpos) for this tick."""
        conf = self.conf
        conf.update(np.asarray(qpos, float))
        constraints = []
        for s in stance:
            self.foot[s].set_target_from_configuration(conf)
            constraints.append(self.foot[s])
        xy = conf.get_transform_frame_to_world("pelvis", "body").translation()[:2]
        up = mink.SE3.from_rotation_and_translation(_yaw_quat(pelvis_yaw), np.array([xy[0], xy[1], pelvis_z]))
        self.pelvis.set_target(up)
        self.torso.set_target(up)
        tasks = [self.pelvis, self.torso, self.posture]
        if swing_side is not None:
            self.swing[swing_side].set_target(self.ankle_target(swing_sole_pos, swing_yaw))
            tasks.append(self.swing[swing_side])
        v = mink.solve_ik(conf, tasks, 1.0, self.cfg.solver, damping=self.cfg.damping, limits=self.limits,
                          constraints=constraints)
        q = conf.q.copy()
        mujoco.mj_integratePos(self.model, q, v, 1.0)
        return q
