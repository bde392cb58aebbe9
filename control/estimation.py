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
    """Leg odometry: the base pose from the soles in contact, each anchored where it landed.

    The contact schedule comes from the controller (``set_contacts``): standing, both soles
    are anchored; walking, the stance sole is. A sole that lands is anchored at its estimated
    position, on the floor plane (``floor_z``).

    What is anchored is one point of each sole, ``contact_point[side]`` (in the sole frame, on
    the sole plane; default the sole centre): the point that stays where it landed. A walking
    stance foot does not stay still as a whole: the swing leg's reaction moment yaws it by
    ~0.1-0.2 rad every step about its front inner corner (the ball of the foot, where the
    ankle strategy puts the centre of pressure), and anchoring the sole centre turns every such
    rotation into a base translation (see control/locomotion/README.md). The measured foot
    orientation (IMU + encoders) then accounts for the rotation about the anchored point.

    The base velocity is that of the sole centre's contact unless ``velocity_at_contact`` (the
    anchored point's): the walking controller's DCM feedback was tuned on the former, and with
    the latter its stance feet yaw more (11 -> 17 deg per step at 0.3 m/s, walk_sequence's yaw
    tracking 0.137 -> 0.158 rad/s).
    """

    def __init__(self, model: pin.Model, table: JointTable,
                 contact_point: dict[str, np.ndarray] | None = None, velocity_at_contact: bool = False):
        self.model = model
        self.data = model.createData()
        self.table = table
        self._sole_ids = {s: model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")}
        self._anchor: dict[str, np.ndarray | None] = {"left": None, "right": None}
        self._slots = table.motor
        self.floor_z = 0.0
        self._last: BaseEstimate | None = None
        self.velocity_at_contact = velocity_at_contact
        self.contact_point = {s: np.zeros(3) for s in ("left", "right")}
        for side, p in (contact_point or {}).items():
            self.contact_point[side] = np.asarray(p, float).reshape(3)

    def joint_state(self, state) -> tuple[np.ndarray, np.ndarray]:
        ms = state.motor_state
        return ms.q[self._slots].astype(float), ms.dq[self._slots].astype(float)

    def reset(self, state, start_xy_yaw: tuple[float, float, float], floor_z: float = 0.0) -> None:
        """Anchor both soles: the robot stands at ``start_xy_yaw`` on a floor at ``floor_z``."""
        q_m, _ = self.joint_state(state)
        quat = np.asarray(state.imu_state.quaternion, dtype=float)
        q = joints_to_pin(self.table, q_m, np.zeros(3), quat)
        pin.framesForwardKinematics(self.model, self.data, q)
        soles = {s: self._point_world(s, np.zeros(3)) for s in self._sole_ids}
        x, y, _ = start_xy_yaw
        z = floor_z - min(p[2] for p in soles.values())
        self.floor_z = floor_z
        self._anchor = {s: p + np.array([x, y, z]) for s, p in soles.items()}

    def set_contacts(self, left: bool, right: bool) -> None:
        """Declare which soles are on the ground from now on (the contact schedule)."""
        for side, on in (("left", left), ("right", right)):
            if not on:
                self._anchor[side] = None
            elif self._anchor[side] is None:
                if self._last is None:
                    raise RuntimeError("LegOdometry: a sole can only land after an update()")
                p = self._point_world(side, self._last.q[0:3])
                self._anchor[side] = np.array([p[0], p[1], self.floor_z])  # the sole lands on the floor
        if all(a is None for a in self._anchor.values()):
            raise ValueError("LegOdometry needs at least one sole in contact")

    def sole_world(self, side: str) -> np.ndarray:
        """Estimated world position of a sole centre (3,), from the last update."""
        return self._last_sole_world(side)

    def _last_sole_world(self, side: str) -> np.ndarray:
        return self.data.oMf[self._sole_ids[side]].translation + self._last.q[0:3]

    def _point_world(self, side: str, base: np.ndarray) -> np.ndarray:
        """The anchored point of a sole in the world, from the current kinematics and ``base``."""
        M = self.data.oMf[self._sole_ids[side]]
        return M.translation + M.rotation @ self.contact_point[side] + base

    def update(self, state) -> BaseEstimate:
        if all(a is None for a in self._anchor.values()):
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
        n = 0
        for side, f in self._sole_ids.items():
            anchor = self._anchor[side]
            if anchor is None:
                continue
            r = d.oMf[f].rotation @ self.contact_point[side]
            p_base += anchor - (d.oMf[f].translation + r)
            vf = pin.getFrameVelocity(m, d, f, pin.LOCAL_WORLD_ALIGNED)
            v_base_world -= vf.linear + (np.cross(vf.angular, r) if self.velocity_at_contact else 0.0)
            n += 1
        p_base /= n
        v_base_world /= n
        q[0:3] = p_base
        R = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).toRotationMatrix()
        v[0:3] = R.T @ v_base_world
        self._last = BaseEstimate(q, v, q_m, dq_m)
        return self._last
