"""The project's G1 model: Menagerie's g1.xml composed with MjSpec.

Additions (nothing is copied from the asset package):
- torque motors in place of the kp=500 position servos; ``ctrl`` is joint torque [N m],
  limited to each joint's ``actuatorfrcrange`` (the motor-driver law runs in the backend);
- a head camera at Unitree's D435 mount on ``torso_link``;
- a palm frame (site) on each hand and a collision box for each rubber hand;
- a pelvis IMU orientation sensor (``framequat``) beside Menagerie's gyro/accelerometer;
- keyframe ``stand``: bent knees, feet flat on the floor.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from . import constants as C
from .assets import g1_xml_path

HAND_GEOM = {"left": "left_hand_collision", "right": "right_hand_collision"}
IMU_QUAT_SENSOR = "imu-pelvis-quat"
IMU_GYRO_SENSOR = "imu-pelvis-angular-velocity"
IMU_ACC_SENSOR = "imu-pelvis-linear-acceleration"


class G1ModelMismatch(RuntimeError):
    """The loaded G1 file disagrees with ``models.g1.constants``."""


def _check_against_constants(spec: mujoco.MjSpec) -> None:
    names = [a.name for a in spec.actuators]
    if tuple(names) != C.JOINT_NAMES:
        raise G1ModelMismatch(
            f"actuator order in g1.xml {names} differs from Unitree's motor order {C.JOINT_NAMES}"
        )
    problems = []
    for js in C.JOINTS:
        j = spec.joint(js.name)
        lo, hi = j.range
        if abs(lo - js.q_min_rad) > 1e-3 or abs(hi - js.q_max_rad) > 1e-3:
            problems.append(f"{js.name}: range [{lo}, {hi}] vs constants [{js.q_min_rad}, {js.q_max_rad}]")
        if abs(j.actfrcrange[1] - js.tau_max_nm) > 1e-6:
            problems.append(f"{js.name}: actuatorfrcrange {j.actfrcrange[1]} vs constants {js.tau_max_nm}")
    if problems:
        raise G1ModelMismatch("g1.xml disagrees with models/g1/constants.py:\n  " + "\n  ".join(problems))


def _camera_quat_in_torso() -> np.ndarray:
    """wxyz rotation of the MuJoCo camera frame in torso_link.

    The D435 link looks along its +x with z up; a MuJoCo camera looks along its -z with y up,
    so camera axes in link coordinates are x_cam = -y_link, y_cam = +z_link; then the link is
    pitched nose-down by HEAD_CAMERA_PITCH_RAD about the torso's y axis.
    """
    R_link_cam = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: cam axes
    p = C.HEAD_CAMERA_PITCH_RAD
    R_torso_link = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, (R_torso_link @ R_link_cam).reshape(-1))
    return q


def add_robot_frames(spec: mujoco.MjSpec) -> None:
    """Add the camera, palm sites, hand colliders and IMU quaternion sensor to a G1 spec."""
    torso = spec.body(C.TORSO_BODY)
    torso.add_camera(
        name=C.HEAD_CAMERA,
        pos=list(C.HEAD_CAMERA_POS_IN_TORSO_M),
        quat=list(_camera_quat_in_torso()),
        fovy=C.HEAD_CAMERA_FOVY_DEG,
    )
    for side in ("left", "right"):
        hand = spec.body(C.HAND_BODIES[side])
        hand.add_site(
            name=C.PALM_SITES[side],
            pos=list(C.PALM_POS_IN_HAND_M[side]),
            quat=list(C.PALM_QUAT_IN_HAND_WXYZ[side]),
            size=[0.01, 0, 0],
            group=5,
            rgba=[0, 1, 0, 1],
        )
        hand.add_geom(
            name=HAND_GEOM[side],
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(C.HAND_BOX_POS_M[side]),
            size=list(C.HAND_BOX_HALF_M),
            group=3,
            density=0.0,  # massless: the rubber hand's mass is already in the link inertia
            rgba=[0.8, 0.5, 0.3, 0.5],
        )
    spec.add_sensor(
        name=IMU_QUAT_SENSOR,
        type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=C.IMU_SITE,
    )


def convert_to_torque_motors(spec: mujoco.MjSpec) -> None:
    """Replace each kp=500 position servo with a torque motor (ctrl in N m, clamped)."""
    for act in spec.actuators:
        js = C.JOINT_BY_NAME[act.name]
        act.set_to_motor()
        act.ctrllimited = 1
        act.ctrlrange = [-js.tau_max_nm, js.tau_max_nm]
        act.inheritrange = 0


def stand_qpos(model: mujoco.MjModel) -> np.ndarray:
    """qpos (MuJoCo order, wxyz base quaternion) of the standing posture, soles on z = 0."""
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    qpos[3] = 1.0
    for name, value in C.STAND_JOINT_POS.items():
        qpos[model.joint(name).qposadr[0]] = value
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    foot_bodies = [model.body(C.FOOT_BODIES[s]).id for s in ("left", "right")]
    lowest = min(
        data.geom_xpos[g][2] - model.geom_size[g][0]
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in foot_bodies and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    )
    qpos[2] = -lowest
    return qpos


def build_g1_spec() -> mujoco.MjSpec:
    """A fresh MjSpec of the project's G1 (no floor; scenes add the world)."""
    spec = mujoco.MjSpec.from_file(str(g1_xml_path()))
    _check_against_constants(spec)
    convert_to_torque_motors(spec)
    add_robot_frames(spec)
    for key in list(spec.keys):
        spec.delete(key)
    spec.add_key(name="stand", qpos=list(_stand_qpos_cached()))
    return spec


@lru_cache(maxsize=1)
def _stand_qpos_cached() -> tuple[float, ...]:
    spec = mujoco.MjSpec.from_file(str(g1_xml_path()))
    return tuple(stand_qpos(spec.compile()))
