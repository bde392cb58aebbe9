"""``sim.perturb``: a simulated robot that is not the model the controllers were built from. Each perturbation is
drawn per seed where it has a range, applied to the simulator only (the world the robot lives in and its
sensors and motor drivers); the controllers' own models (Pinocchio, the planning world) stay nominal, and they see
the perturbed robot only through LowState. All zero (the default) changes nothing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import mujoco
import numpy as np

from models.config import NonNegative, Range, to_dict
from models.g1 import constants as C


@dataclass
class PerturbConfig:
    link_mass_pct: Annotated[float, Range(0.0, 50.0)] = 0.0  # each robot link's mass and inertia x (1 + U(-p, p) %)
    torso_payload_kg: Annotated[float, Range(0.0, 20.0)] = 0.0  # a point mass at the torso link's origin
    foot_friction: Annotated[float, Range(0.0, 2.0)] = 0.0  # > 0: the foot geoms' sliding friction (model: 1.0)
    floor_tilt_deg: tuple[float, float] = (0.0, 0.0)  # (about x, about y): the floor plane tilted about the start point
    motor_latency_steps: Annotated[int, Range(0, 10)] = 0  # a LowCmd reaches the drivers this many 2 ms steps late
    imu_gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # the IMU mounted turned by (roll, pitch) from the pelvis: its orientation, gyro and accelerometer in that frame
    imu_tilt_bias_rad: tuple[float, float] = (0.0, 0.0)
    encoder_noise_rad: NonNegative = 0.0  # white noise on every motor's q, standard deviation
    link_com_offset_m: Annotated[float, Range(0.0, 0.05)] = 0.0  # each robot link's CoM moved U(-d, d) per axis
    joint_frictionloss_nm: Annotated[float, Range(0.0, 10.0)] = 0.0  # dry friction added on every robot joint
    armature_pct: Annotated[float, Range(0.0, 100.0)] = 0.0  # each joint's armature x (1 + U(-p, p) %)
    torque_scale_pct: Annotated[float, Range(0.0, 50.0)] = 0.0  # per motor: torque constant error, U(-p, p) %
    torque_limit_derate_pct: Annotated[float, Range(0.0, 80.0)] = 0.0  # every motor's torque limit lowered by p %
    gain_scale_pct: Annotated[float, Range(0.0, 50.0)] = 0.0  # per motor: the drivers' kp and kd off by U(-p, p) %
    camera_offset_m: Annotated[float, Range(0.0, 0.05)] = 0.0  # the head camera moved U(-d, d) per axis
    camera_tilt_rad: Annotated[float, Range(0.0, 0.1)] = 0.0  # ... and turned by this angle about a random axis

    @property
    def active(self) -> bool:
        return to_dict(self) != to_dict(PerturbConfig())


def perturb_world(world, cfg: PerturbConfig, seed: int) -> dict:
    """Change the world's compiled model in place (masses, inertias, foot friction, the floor); returns what was
    drawn. The world is the simulator's: never the controllers' planning world."""
    model = world.model
    rng = np.random.default_rng([seed, 35])
    drawn: dict = {}
    if cfg.link_mass_pct > 0:
        bodies = [b for b in range(model.nbody) if model.body_rootid[b] == model.body(C.BASE_BODY).id]
        scale = 1.0 + rng.uniform(-cfg.link_mass_pct, cfg.link_mass_pct, len(bodies)) / 100.0
        model.body_mass[bodies] *= scale
        model.body_inertia[bodies] *= scale[:, None]
        drawn["link_mass_scale"] = dict(zip((model.body(b).name for b in bodies), scale.tolist()))
    if cfg.torso_payload_kg > 0:
        # a point mass at the body's origin: mass and the parallel-axis shift of the inertia about the (moved) CoM
        b = model.body(C.TORSO_BODY).id
        m0, c0, m1 = model.body_mass[b], model.body_ipos[b].copy(), cfg.torso_payload_kg
        c = c0 * m0 / (m0 + m1)
        model.body_mass[b] = m0 + m1
        model.body_ipos[b] = c
        shift = m0 * (np.dot(c0 - c, c0 - c) * np.eye(3) - np.outer(c0 - c, c0 - c)) \
            + m1 * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        model.body_inertia[b] += np.diag(shift)  # the principal axes are kept (a small payload)
    root = model.body(C.BASE_BODY).id
    robot = [b for b in range(model.nbody) if model.body_rootid[b] == root]
    dofs = [d for d in range(6, model.nv) if model.body_rootid[model.dof_bodyid[d]] == root]
    if cfg.link_com_offset_m > 0:
        off = rng.uniform(-cfg.link_com_offset_m, cfg.link_com_offset_m, (len(robot), 3))
        model.body_ipos[robot] += off
        drawn["link_com_offset_m"] = dict(zip((model.body(b).name for b in robot), off.tolist()))
    if cfg.joint_frictionloss_nm > 0:
        model.dof_frictionloss[dofs] += cfg.joint_frictionloss_nm
    if cfg.armature_pct > 0:
        model.dof_armature[dofs] *= 1.0 + rng.uniform(-cfg.armature_pct, cfg.armature_pct, len(dofs)) / 100.0
    if cfg.camera_offset_m > 0 or cfg.camera_tilt_rad > 0:
        cam = model.camera(C.HEAD_CAMERA).id
        model.cam_pos[cam] += rng.uniform(-cfg.camera_offset_m, cfg.camera_offset_m, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        dq = np.zeros(4)
        mujoco.mju_axisAngle2Quat(dq, axis, cfg.camera_tilt_rad)
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, model.cam_quat[cam].copy(), dq)
        model.cam_quat[cam] = q
        drawn["camera_tilt_axis"] = axis.tolist()
    if cfg.foot_friction > 0:
        model.geom_friction[world.foot_geoms, 0] = cfg.foot_friction
    if any(cfg.floor_tilt_deg):
        # the floor plane turned about the robot's start point; gravity, tables and what lies on them stay level,
        # so the robot walks on a slope among level furniture
        model.geom_pos[world.floor_geom, :2] = world.scene.robot_start_xy_yaw[:2]
        q = np.zeros(4)
        mujoco.mju_euler2Quat(q, np.radians([*cfg.floor_tilt_deg, 0.0]), "XYZ")
        model.geom_quat[world.floor_geom] = q
    mujoco.mj_setConst(model, mujoco.MjData(model))  # keyframes, body subtree masses after the changes
    return drawn

