"""Pinocchio model of the G1 (free-flyer base) with the project's palm and sole frames.

Conventions: Pinocchio q = [p_base_world (3), quat_base xyzw (4), joints]; v = [v_base in the
base frame (3), w_base in the base frame (3), joint rates]. MuJoCo qpos stores the quaternion
wxyz and qvel the base linear velocity in the world frame; ``mj_to_pin`` converts both.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from models.g1 import constants as C
from models.g1.assets import g1_xml_path
from models.g1.joint_table import JointTable

PALM_FRAMES = {s: f"{s}_palm" for s in ("left", "right")}
SOLE_FRAMES = {s: f"{s}_sole" for s in ("left", "right")}


@lru_cache(maxsize=1)
def _base_model() -> pin.Model:
    model = pin.buildModelFromMJCF(str(g1_xml_path()))
    for side in ("left", "right"):
        hand = model.getFrameId(C.HAND_BODIES[side])
        q = C.PALM_QUAT_IN_HAND_WXYZ[side]
        R = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
        model.addFrame(pin.Frame(PALM_FRAMES[side], model.frames[hand].parentJoint, hand,
                                 model.frames[hand].placement * pin.SE3(R, np.array(C.PALM_POS_IN_HAND_M[side])),
                                 pin.FrameType.OP_FRAME))
        foot = model.getFrameId(C.FOOT_BODIES[side])
        model.addFrame(pin.Frame(SOLE_FRAMES[side], model.frames[foot].parentJoint, foot,
                                 model.frames[foot].placement * pin.SE3(np.eye(3), np.array(C.SOLE_CENTER_M)),
                                 pin.FrameType.OP_FRAME))
    return model


def build_pin_model() -> pin.Model:
    """A fresh copy of the G1 Pinocchio model (g1.xml; palm and sole frames added)."""
    return pin.Model(_base_model())


def base_yaw(q: np.ndarray) -> float:
    """Heading of the base of a Pinocchio configuration (``q[3:7]`` quaternion xyzw) [rad]."""
    x, y, z, w = q[3:7]
    return float(pin.rpy.matrixToRpy(pin.Quaternion(w, x, y, z).toRotationMatrix())[2])


def base_velocity_world(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Linear velocity of the base in world axes (Pinocchio's free-flyer ``v[0:3]`` is in the base frame) [m/s]."""
    x, y, z, w = q[3:7]
    return pin.Quaternion(w, x, y, z).toRotationMatrix() @ np.asarray(v[0:3], float)


def mj_to_pin(table: JointTable, qpos: np.ndarray, qvel: np.ndarray | None = None):
    """MuJoCo state -> Pinocchio (q xyzw, v with the base velocity in the base frame).

    The G1's free joint is MuJoCo's first joint (qpos[0:7], qvel[0:6]); scenes add their
    bodies after the robot. Joints are mapped by name through the joint table.
    """
    q = np.zeros(36)
    q[0:3] = qpos[0:3]
    w, x, y, z = qpos[3:7]
    q[3:7] = [x, y, z, w]
    q[table.pin_q] = qpos[table.mj_qpos]
    if qvel is None:
        return q
    v = np.zeros(35)
    R = pin.Quaternion(w, x, y, z).toRotationMatrix()
    v[0:3] = R.T @ qvel[0:3]
    v[3:6] = qvel[3:6]
    v[table.pin_v] = qvel[table.mj_qvel]
    return q, v


def pin_to_mj_qpos(table: JointTable, q: np.ndarray, nq_mj: int = 36) -> np.ndarray:
    """Pinocchio q (xyzw) -> the G1 part of a MuJoCo qpos (wxyz); other entries zero."""
    qpos = np.zeros(nq_mj)
    qpos[0:3] = q[0:3]
    x, y, z, w = q[3:7]
    qpos[3:7] = [w, x, y, z]
    qpos[table.mj_qpos] = q[table.pin_q]
    return qpos


def joints_to_pin(table: JointTable, q_motor: np.ndarray, base_pos, base_quat_wxyz) -> np.ndarray:
    """Build Pinocchio q from base pose and joint angles in Unitree motor order."""
    q = np.zeros(36)
    q[0:3] = base_pos
    w, x, y, z = base_quat_wxyz
    q[3:7] = [x, y, z, w]
    q[table.pin_q] = q_motor
    return q
