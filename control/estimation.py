"""Base state estimation from LowState only: IMU orientation and gyro, joint encoders, and
leg odometry under the contact schedule's assumption (the soles in contact do not slip), optionally
fused with the IMU's accelerometer (``ImuLegFilter``), which catches the soles that do slip.

The estimator is initialised with the robot's known start pose on a flat floor (as an
operator places a real robot); after that it never reads simulator ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from models.config import Positive
from models.g1 import constants as C
from models.g1.joint_table import JointTable

from . import kalman
from .kinematics import SOLE_FRAMES, joints_to_pin
from .numeric import cross3, index_or_slice


@dataclass
class BaseEstimate:
    """Estimated robot state. ``q``/``v`` are Pinocchio vectors (xyzw quaternion, local base velocity)."""

    q: np.ndarray  # (36,)
    v: np.ndarray  # (35,)
    q_motor: np.ndarray  # (29,) joint angles, motor order [rad]
    dq_motor: np.ndarray  # (29,) [rad/s]


@dataclass
class ImuFusionConfig:
    """Noise model of ``ImuLegFilter`` (standard deviations; ``enabled`` switches the fusion on)."""

    enabled: bool = True
    acc_noise: Positive = 0.02  # accelerometer white noise and unmodelled vibration [m/s^2 per sqrt(Hz)]
    acc_bias_walk: Positive = 0.002  # random walk of the accelerometer bias [m/s^2 per sqrt(s)]
    acc_bias_prior: Positive = 0.1  # bias at start [m/s^2] (estimated while the robot stands)
    contact_walk: Positive = 0.002  # random walk of an anchored contact point [m per sqrt(s)]
    kinematics_noise: Positive = 0.0005  # the contact point relative to the IMU from the encoders [m]
    # chi^2 of a contact's innovation (3 dof) above which it is taken to slip. Low on purpose: the walking stance
    # foot creeps (~1 cm in 0.1 s), which a 99.9 % gate (16.3) only half catches (3 s at 0.3 m/s: 17 mm off
    # against 8 mm with 4); a false alarm costs little, the prior widens by the (small) innovation only
    slip_gate: Positive = 4.0
    floor_noise: Positive = 0.002  # an anchored contact point's height above the floor plane [m]


class ImuLegFilter:
    """Linear Kalman filter fusing the IMU accelerometer with leg kinematics (Bloesch et al. 2012, "State
    estimation for legged robots"; the MIT Cheetah 3 estimator, Bledt et al. 2018, in its linear form).

    State (world frame): the IMU's position p and velocity v, the anchored contact point of each sole f_l, f_r,
    and the accelerometer bias b (IMU frame). The orientation R comes from the IMU (not estimated here), so the
    model is linear:

        predict   p += v dt + a dt^2 / 2,  v += a dt,  a = R (acc - b) + g;   f_i: a slow random walk
        measure   f_i - p = R r_i  (r_i: the contact point from the IMU, by the encoders),  f_i,z = floor

    Leg odometry alone puts any slip of the anchored point into the base. Here a contact point whose
    measurement disagrees with the accelerometer's prediction beyond a chi^2 gate (``slip_gate``) is taken to
    slip: its prior is widened by the disagreement, so the point takes the motion and the base keeps what the
    accelerometer says (``slipping`` flags it per tick). While the robot stands the bias is observable and
    converges. The horizontal position is still unobservable in the absolute sense (it drifts), only more
    slowly.
    """

    G = np.array([0.0, 0.0, -9.81])

    def __init__(self, cfg: ImuFusionConfig):
        self.cfg = cfg
        self.x = np.zeros(15)
        self.P = np.eye(15) * 1e-8
        self.on = {"left": False, "right": False}
        self.slipping = {"left": False, "right": False}
        self._sl = {"left": slice(6, 9), "right": slice(9, 12)}
        self._F = np.eye(15)  # the prediction's transition matrix, its blocks set every predict
        self._Q: dict[tuple, np.ndarray] = {}  # (dt, contacts) -> the process noise's diagonal, built once each
        self._meas: dict[tuple, tuple] = {}  # the sides in contact -> their measurement's arrays, built once each

    def reset(self, p_imu: np.ndarray, contacts: dict[str, np.ndarray]) -> None:
        """Start at rest at ``p_imu`` with the given soles anchored at their world contact points."""
        c = self.cfg
        self.x[:] = 0.0
        self.x[0:3] = p_imu
        self.P = np.eye(15) * 1e-10
        self.P[12:15, 12:15] = np.eye(3) * c.acc_bias_prior**2
        self.on = {s: False for s in self.on}
        for side, f in contacts.items():
            self.land(side, f - p_imu)

    def land(self, side: str, r_world: np.ndarray) -> None:
        """Anchor a sole whose contact point is ``r_world`` from the IMU (kinematics); it lands on the floor."""
        i, p = self._sl[side], slice(0, 3)
        self.x[i] = self.x[p] + r_world
        self.P[i, :] = self.P[p, :]
        self.P[:, i] = self.P[:, p]
        self.P[i, i] = self.P[p, p] + np.eye(3) * self.cfg.kinematics_noise**2
        self.on[side] = True

    def lift(self, side: str) -> None:
        self.on[side] = False

    def predict(self, dt: float, R: np.ndarray, acc: np.ndarray) -> None:
        c = self.cfg
        key = (dt, self.on["left"], self.on["right"])
        Q = self._Q.get(key)
        if Q is None:
            Q = self._Q[key] = np.zeros(15)
            Q[3:6] = c.acc_noise**2 * dt
            Q[12:15] = c.acc_bias_walk**2 * dt
            for side, on in self.on.items():
                Q[self._sl[side]] = (c.contact_walk**2 if on else 1.0) * dt
        self.P = kalman.predict(self.x, self.P, self._F, Q, float(dt), np.ascontiguousarray(R, float),
                                np.ascontiguousarray(acc, float), self.G)

    def correct(self, r_world: dict[str, np.ndarray], floor_z: float) -> None:
        """Update with each anchored sole's contact point from the IMU, ``r_world[side]`` (world axes).

        Slip: a contact point whose kinematics disagree with the body's (accelerometer-predicted) motion beyond the
        gate has moved; its prior is widened by the disagreement so the contact takes it (a contact's block of the
        innovation covariance does not depend on the other contact's prior, so one serves every gate)."""
        sides = tuple(s for s, on in self.on.items() if on)
        H, R, z, gate, slots = self._measurement(sides)
        for k, side in enumerate(sides):
            z[4 * k:4 * k + 3] = r_world[side]
            z[4 * k + 3] = floor_z
        slipping = np.zeros(len(sides), np.bool_)
        self.P = kalman.correct(self.x, self.P, H, R, z, gate, slots, float(self.cfg.slip_gate), slipping)
        self.slipping = {"left": False, "right": False}
        for k, side in enumerate(sides):
            self.slipping[side] = bool(slipping[k])

    def _measurement(self, sides: tuple) -> tuple:
        """(H, diag(noise), the measurement vector to fill, each contact's three rows, each contact's first state row)
        for the contact points of ``sides``: each point relative to the IMU, and its height."""
        if sides not in self._meas:
            c = self.cfg
            H = np.zeros((4 * len(sides), 15))
            noise = []
            for k, side in enumerate(sides):
                i, r = self._sl[side], slice(4 * k, 4 * k + 3)
                H[r, 0:3] = -np.eye(3)
                H[r, i] = np.eye(3)
                H[4 * k + 3, i.start + 2] = 1.0
                noise += [c.kinematics_noise**2] * 3 + [c.floor_noise**2]
            gate = np.array([[4 * k, 4 * k + 1, 4 * k + 2] for k in range(len(sides))], np.int64).reshape(-1, 3)
            slots = np.array([self._sl[side].start for side in sides], np.int64)
            self._meas[sides] = (H, np.diag(noise), np.zeros(4 * len(sides)), gate, slots)
        return self._meas[sides]

    @property
    def position(self) -> np.ndarray:
        return self.x[0:3]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[3:6]

    @property
    def bias(self) -> np.ndarray:
        return self.x[12:15]


MAX_MOUNT_TILT_RAD = 0.05  # the largest IMU mounting tilt ``LegOdometry`` calibrates away (about 3 degrees)


def _rot(quat_wxyz) -> np.ndarray:
    return pin.Quaternion(*map(float, quat_wxyz)).toRotationMatrix()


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
    rotation into a base translation (docs/walking.md). The measured foot
    orientation (IMU + encoders) then accounts for the rotation about the anchored point.

    With ``imu`` (an enabled ``ImuFusionConfig``) the base *position* comes from ``ImuLegFilter`` instead: the
    same anchored points, measured by the same kinematics, fused with the accelerometer (``dt_s``: the update
    period), so an anchored point that slides moves in the estimate instead of the base. The velocity stays the
    kinematic one below.

    The base velocity is that of the sole centre's contact unless ``velocity_at_contact`` (the
    anchored point's): the walking controller's DCM feedback was tuned on the former, and with
    the latter its stance feet yaw more (11 -> 17 deg per step at 0.3 m/s, walk_sequence's yaw
    tracking 0.137 -> 0.158 rad/s).

    With ``velocity_crossover_hz`` > 0 the base velocity is a complementary filter instead: the IMU point's velocity
    from the kinematics, low-passed at that frequency, plus the accelerometer's integral, high-passed at it (bias
    from ``ImuLegFilter`` when fused, else none). A stance foot that rolls or chatters on its edge reads in the
    kinematics as base motion (1-2 m/s swings at ~125 Hz, docs/walking.md) that the accelerometer does
    not feel; below the crossover the kinematics rule, so the estimate does not drift. 0: the kinematic velocity.

    With ``velocity_slew_m_s2`` > 0 (it takes precedence) the base velocity is gated instead: each update the
    accelerometer's prediction (v + a dt) moves toward the kinematic velocity by at most ``velocity_slew_m_s2 * dt``
    per axis. The kinematics set the level (no drift) and pass whole-body motion; a sole's rocking, whose kinematic
    velocity changes by metres per second within a few ticks, is cut to what the slew allows (walking controller
    default 10 m/s^2: after a push, spikes of 3.8 m/s become 0.3, docs/walking.md). A real push, a
    force, is in the accelerometer; a simulated one, an instant velocity change, reaches the estimate within
    (0.3 m/s) / slew = 30 ms.
    """

    def __init__(self, model: pin.Model, table: JointTable,
                 contact_point: dict[str, np.ndarray] | None = None, velocity_at_contact: bool = False,
                 imu: ImuFusionConfig | None = None, dt_s: float = 0.002, velocity_crossover_hz: float = 0.0,
                 velocity_slew_m_s2: float = 0.0, calibrate_mount: bool = True):
        self.model = model
        self.calibrate_mount = calibrate_mount
        self.mount = np.eye(3)  # the IMU frame -> the base frame as calibrated at ``reset`` (identity: as modelled)
        self._mounted = False  # the mount differs from the identity
        self.mount_tilt_rad: float | None = None  # the tilt the last calibration measured (applied up to the cap)
        self.imu = ImuLegFilter(imu) if imu is not None and imu.enabled else None
        self.dt = dt_s
        self._r_imu = np.array(C.IMU_POS_IN_PELVIS_M)
        self.data = model.createData()
        self.table = table
        self._sole_ids = {s: model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")}
        self._anchor: dict[str, np.ndarray | None] = {"left": None, "right": None}
        self._slots = index_or_slice(table.motor)
        self._pin_v = index_or_slice(table.pin_v)
        self.floor_z = 0.0
        self._last: BaseEstimate | None = None
        self.velocity_at_contact = velocity_at_contact
        if not velocity_crossover_hz >= 0:
            raise ValueError(f"LegOdometry: velocity_crossover_hz must be >= 0, got {velocity_crossover_hz}")
        self._alpha_v = 1.0 - np.exp(-2 * np.pi * velocity_crossover_hz * dt_s) if velocity_crossover_hz > 0 else 1.0
        if not velocity_slew_m_s2 >= 0:
            raise ValueError(f"LegOdometry: velocity_slew_m_s2 must be >= 0, got {velocity_slew_m_s2}")
        self._slew = velocity_slew_m_s2 * dt_s  # the most the kinematics may pull per update beyond the accelerometer
        self._v_imu: np.ndarray | None = None  # the complementary filter's IMU velocity (world)
        self._sole_w: dict[str, np.ndarray] = {}  # the soles' world positions of the last update
        self.contact_point = {s: np.zeros(3) for s in ("left", "right")}
        for side, p in (contact_point or {}).items():
            self.contact_point[side] = np.asarray(p, float).reshape(3)

    def joint_state(self, state) -> tuple[np.ndarray, np.ndarray]:
        ms = state.motor_state
        return ms.q[self._slots].astype(float), ms.dq[self._slots].astype(float)

    @property
    def last(self) -> BaseEstimate | None:
        """The estimate of the last ``update`` (None before the first)."""
        return self._last

    def reset(self, state, start_xy_yaw: tuple[float, float, float], floor_z: float = 0.0) -> None:
        """Anchor both soles: the robot stands at ``start_xy_yaw`` on a floor at ``floor_z``. With
        ``calibrate_mount`` the IMU's mounting tilt is measured first (``calibrate_imu_mount``) and applied when it
        is at most ``MAX_MOUNT_TILT_RAD``."""
        q_m, _ = self.joint_state(state)
        self.mount, self._mounted = np.eye(3), False
        if self.calibrate_mount:
            M = self.calibrate_imu_mount(state)
            self.mount_tilt_rad = float(np.linalg.norm(pin.log3(M)))
            # more than a mounting error: the soles are not flat on a level floor (a robot on a gantry, a slope);
            # the IMU is then taken as mounted as modelled
            if self.mount_tilt_rad <= MAX_MOUNT_TILT_RAD:
                self.mount, self._mounted = M, True
                self._mount_q_inv = pin.Quaternion(M.T)  # the base in the IMU frame, once: every reading turns by it
        quat, _, _ = self.imu_reading(state)
        q = joints_to_pin(self.table, q_m, np.zeros(3), quat)
        pin.framesForwardKinematics(self.model, self.data, q)
        soles = {s: self._point_world(s, np.zeros(3)) for s in self._sole_ids}
        x, y, _ = start_xy_yaw
        z = floor_z - min(p[2] for p in soles.values())
        self.floor_z = floor_z
        self._anchor = {s: p + np.array([x, y, z]) for s, p in soles.items()}
        if self.imu is not None:
            self.imu.reset(np.array([x, y, z]) + _rot(quat) @ self._r_imu, dict(self._anchor))
        self._v_imu = None

    def calibrate_imu_mount(self, state) -> np.ndarray:
        """The IMU's mounting rotation (its frame -> the base frame), measured standing with both soles flat on a
        level floor: the rotation that turns the soles' normal by the encoders onto the IMU's vertical. Only the
        tilt is observable; a floor that is not level reads as a mount tilt of the floor's slope."""
        q_m, _ = self.joint_state(state)
        R = _rot(state.imu_state.quaternion)
        pin.framesForwardKinematics(self.model, self.data, joints_to_pin(self.table, q_m, np.zeros(3), np.array(
            [0.0, 0.0, 0.0, 1.0])))
        n = sum(self.data.oMf[f].rotation[:, 2] for f in self._sole_ids.values())  # the soles' normal, base frame
        return pin.Quaternion.FromTwoVectors(R.T @ np.array([0.0, 0.0, 1.0]), n).matrix()

    def imu_reading(self, state) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The base's orientation (wxyz quaternion, unit), angular velocity and specific force (base frame) from the
        IMU, through the calibrated mount."""
        imu = state.imu_state
        w, x, y, z = np.asarray(imu.quaternion, float).tolist()
        gyro, acc = np.asarray(imu.gyroscope, float), np.asarray(imu.accelerometer, float)
        if not self._mounted:
            quat = np.array([w, x, y, z])
            return quat / np.linalg.norm(quat), gyro, acc
        qb = pin.Quaternion(w, x, y, z).normalized() * self._mount_q_inv
        return np.array([qb.w, qb.x, qb.y, qb.z]), self.mount @ gyro, self.mount @ acc

    def set_contacts(self, left: bool, right: bool) -> None:
        """Declare which soles are on the ground from now on (the contact schedule)."""
        for side, on in (("left", left), ("right", right)):
            if not on:
                self._anchor[side] = None
                if self.imu is not None:
                    self.imu.lift(side)
            elif self._anchor[side] is None:
                if self._last is None:
                    raise RuntimeError("LegOdometry: a sole can only land after an update()")
                p = self._point_world(side, self._last.q[0:3])
                self._anchor[side] = np.array([p[0], p[1], self.floor_z])  # the sole lands on the floor
                if self.imu is not None:
                    self.imu.land(side, self._point_world(side, np.zeros(3)) - self._imu_world)
        if all(a is None for a in self._anchor.values()):
            raise ValueError("LegOdometry needs at least one sole in contact")

    def sole_world(self, side: str) -> np.ndarray:
        """Estimated world position of a sole centre (3,), from the last update."""
        return self._last_sole_world(side)

    def _last_sole_world(self, side: str) -> np.ndarray:
        p = self._sole_w.get(side)  # each sole once per update: reading oMf from Pinocchio costs microseconds
        if p is None:
            p = self._sole_w[side] = self.data.oMf[self._sole_ids[side]].translation + self._last.q[0:3]
        return p.copy()

    def _point_world(self, side: str, base: np.ndarray) -> np.ndarray:
        """The anchored point of a sole in the world, from the current kinematics and ``base``."""
        M = self.data.oMf[self._sole_ids[side]]
        return M.translation + M.rotation @ self.contact_point[side] + base

    def _complementary(self, R: np.ndarray, gyro: np.ndarray, acc: np.ndarray, v_base_kin: np.ndarray) -> np.ndarray:
        """The base velocity (world) from the kinematic one and the accelerometer: ``velocity_crossover_hz``'s
        linear complementary filter, or ``velocity_slew_m_s2``'s gate (the accelerometer's prediction, moved toward
        the kinematics by at most the slew times the period per update, per axis)."""
        w_world = R @ gyro
        lever = cross3(w_world, self._imu_world)  # the IMU point's velocity relative to the base origin
        v_kin = v_base_kin + lever
        if self._v_imu is None:
            self._v_imu = v_kin.copy()
        else:
            bias = self.imu.bias if self.imu is not None else 0.0
            self._v_imu += (R @ (acc - bias) + ImuLegFilter.G) * self.dt
            if self._slew > 0:
                self._v_imu += (v_kin - self._v_imu).clip(-self._slew, self._slew)
            else:
                self._v_imu += self._alpha_v * (v_kin - self._v_imu)
        return self._v_imu - lever

    def update(self, state) -> BaseEstimate:
        if self._anchor["left"] is None and self._anchor["right"] is None:
            raise RuntimeError("LegOdometry.reset() must be called with the start pose first")
        self._sole_w = {}
        q_m, dq_m = self.joint_state(state)
        quat, gyro, acc = self.imu_reading(state)
        q = joints_to_pin(self.table, q_m, np.zeros(3), quat)
        v = np.zeros(35)
        v[3:6] = gyro
        v[self._pin_v] = dq_m
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        p_base = np.zeros(3)
        v_base_world = np.zeros(3)
        points = {}  # each anchored point from the base origin, world axes
        for side, f in self._sole_ids.items():
            anchor = self._anchor[side]
            if anchor is None:
                continue
            M = d.oMf[f]
            r = M.rotation @ self.contact_point[side]
            points[side] = M.translation + r
            p_base += anchor - points[side]
            vf = pin.getFrameVelocity(m, d, f, pin.LOCAL_WORLD_ALIGNED)
            v_base_world -= vf.linear + (cross3(vf.angular, r) if self.velocity_at_contact else 0.0)
        p_base /= len(points)
        v_base_world /= len(points)
        R = _rot(quat)
        self._imu_world = R @ self._r_imu  # the IMU from the base origin, world axes
        if self.imu is not None:
            self.imu.predict(self.dt, R, acc)
            self.imu.correct({s: pt - self._imu_world for s, pt in points.items()}, self.floor_z)
            p_base = self.imu.position - self._imu_world
        if self._alpha_v < 1.0 or self._slew > 0:
            v_base_world = self._complementary(R, gyro, acc, v_base_world)
        q[0:3] = p_base
        v[0:3] = R.T @ v_base_world
        self._last = BaseEstimate(q, v, q_m, dq_m)
        return self._last
