"""Base state estimation from LowState only: IMU orientation and gyro, joint encoders, and
leg odometry under the standing contact assumption (both soles flat and not slipping).

The estimator is initialised with the robot's known start pose on a flat floor (as an
operator places a real robot); after that it never reads simulator ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from models.g1.joint_table import JointTable

from .kinematics import SOLE_FRAMES, joints_to_pin


@dataclass
class BaseEstimate:
    """Estimated robot state. ``q``/``v`` are Pinocchio vectors (xyzw quaternion, local base velocity)."""

    q: np.ndarray  # (36,)
    v: np.ndarray  # (35,)
    q_motor: np.ndarray  # (29,) joint angles, motor order [rad]
    dq_motor: np.ndarray  # (29,) [rad/s]


class LegOdometry:
    """Standing leg odometry: base position from the soles' fixed world poses."""

    def __init__(self, model: pin.Model, table: JointTable):
        self.model = model
        self.data = model.createData()
        self.table = table
        self._sole_ids = [model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")]
        self._p_sole_world: list[np.ndarray] | None = None
        self._slots = table.motor

    def joint_state(self, state) -> tuple[np.ndarray, np.ndarray]:
        ms = state.motor_state
        return ms.q[self._slots].astype(float), ms.dq[self._slots].astype(float)

    def reset(self, state, start_xy_yaw: tuple[float, float, float], floor_z: float = 0.0) -> None:
        """Anchor the soles in the world: the robot stands at ``start_xy_yaw`` on a floor at ``floor_z``."""
        q_m, _ = self.joint_state(state)
        quat = np.asarray(state.imu_state.quaternion, dtype=float)
        q = joints_to_pin(self.table, q_m, np.zeros(3), quat)
        pin.framesForwardKinematics(self.model, self.data, q)
        soles = [self.data.oMf[f].translation.copy() for f in self._sole_ids]
        x, y, _ = start_xy_yaw
        z = floor_z - min(p[2] for p in soles)
        self._p_sole_world = [p + np.array([x, y, z]) for p in soles]

    def update(self, state) -> BaseEstimate:
        if self._p_sole_world is None:
            raise RuntimeError("LegOdometry.reset() must be called with the start pose first")
        q_m, dq_m = self.joint_state(state)
        quat = np.asarray(state.imu_state.quaternion, dtype=float)
        quat = quat / np.linalg.norm(quat)
        q = joints_to_pin(self.table, q_m, np.zeros(3), quat)
        v = np.zeros(35)
        v[3:6] = state.imu_state.gyroscope  # the pelvis IMU frame is the base frame
        v[self.table.pin_v] = dq_m
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        p_base = np.zeros(3)
        v_base_world = np.zeros(3)
        for f, p_w in zip(self._sole_ids, self._p_sole_world):
            p_base += p_w - d.oMf[f].translation
            v_base_world -= pin.getFrameVelocity(m, d, f, pin.LOCAL_WORLD_ALIGNED).linear
        p_base /= 2
        v_base_world /= 2
        q[0:3] = p_base
        R = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).toRotationMatrix()
        v[0:3] = R.T @ v_base_world
        return BaseEstimate(q, v, q_m, dq_m)
