"""Walker stage 1, the state estimate: leg odometry (IMU + encoders + the walker's contact schedule, its position
fused with the accelerometer, its velocity gated by it) -> base state, the measured CoM and its filtered velocity.
The one Pinocchio model/data of the walker lives here; the later stages read the soles' poses from it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from models.config import Annotated, Positive, Range
from models.g1.joint_table import JointTable
from models.g1.messages import LowState

from ..estimation import BaseEstimate, ImuFusionConfig, LegOdometry
from ..kinematics import SOLE_FRAMES
from . import gait as G


@dataclass
class EstimatorConfig:
    """``walking.estimator``."""

    # the point of the stance sole that stays put, (forward of the sole centre, towards the other foot) [m]: the
    # front inner contact sphere of the sole, about which the stance foot yaws every step; (0, 0): the sole centre
    contact_point_m: tuple[float, float] = (0.085, 0.03)
    # the base position from the accelerometer fused with the leg kinematics (``estimation.ImuLegFilter``;
    # ``imu.enabled: false``: the kinematics alone); the base velocity is the kinematic one either way
    imu: ImuFusionConfig = field(default_factory=ImuFusionConfig)
    # the base velocity gated by the accelerometer: its prediction pulled toward the kinematics by at most this
    # acceleration [m/s^2]; a rocking stance sole reads as 1-3 m/s spikes of kinematic velocity after pushes
    vel_slew_m_s2: Annotated[float, Range(lo=0.0, zero="off: the kinematic velocity")] = 10.0
    com_vel_filter_hz: Positive = 20.0  # first-order low-pass on the measured CoM velocity
    # the IMU's mounting tilt measured at the standing start against the soles' normal by the encoders
    # (``estimation.LegOdometry.calibrate_imu_mount``); false: the IMU frame is the pelvis frame, as modelled
    imu_mount_calibration: bool = True


def sole_yaw(R: np.ndarray) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


class WalkingEstimator:
    """``update(state)`` once per tick, first: it runs the kinematics every later stage reads."""

    def __init__(self, pin_model: pin.Model, table: JointTable, dt_s: float, cfg: EstimatorConfig):
        self.cfg, self.m, self.d, self.dt = cfg, pin_model, pin_model.createData(), dt_s
        cx, cy = cfg.contact_point_m
        self.odometry = LegOdometry(pin_model, table, {"left": (cx, -cy, 0.0), "right": (cx, cy, 0.0)},
                                    imu=cfg.imu, dt_s=dt_s, velocity_slew_m_s2=cfg.vel_slew_m_s2,
                                    calibrate_mount=cfg.imu_mount_calibration)
        self.mass = float(pin.computeTotalMass(pin_model))
        self.sole = {s: pin_model.getFrameId(SOLE_FRAMES[s]) for s in ("left", "right")}
        self._yaw: dict[str, float] = {}  # the soles' yaws of the last update
        self._a_vel = 1.0 - np.exp(-2 * np.pi * cfg.com_vel_filter_hz * dt_s)  # the CoM velocity filter's gain

    def reset(self, state: LowState, start_xy_yaw) -> tuple[BaseEstimate, np.ndarray, dict]:
        """(estimate, CoM (3,) [m], the soles' poses (x, y, yaw) on the floor) at the start pose."""
        self.odometry.reset(state, start_xy_yaw)
        est = self.odometry.update(state)
        m, d = self.m, self.d
        pin.framesForwardKinematics(m, d, est.q)
        c = pin.centerOfMass(m, d, est.q).copy()
        feet = {}
        for s in ("left", "right"):
            p = self.odometry.sole_world(s)
            feet[s] = np.array([p[0], p[1], sole_yaw(d.oMf[self.sole[s]].rotation)])
        self.v_filt = np.zeros(3)
        return est, c, feet

    def update(self, state: LowState) -> tuple[BaseEstimate, np.ndarray, np.ndarray]:
        """(estimate, measured CoM (3,) [m], its low-passed velocity (3,) [m/s])."""
        est = self.odometry.update(state)
        m, d = self.m, self.d
        pin.centerOfMass(m, d, est.q, est.v)  # the forward kinematics (positions, velocities) once, and the CoM
        pin.computeJointJacobians(m, d)  # from those placements
        pin.updateFramePlacements(m, d)
        self._yaw = {}
        c_meas = d.com[0].copy()
        self.v_filt += self._a_vel * (d.vcom[0] - self.v_filt)
        return est, c_meas, self.v_filt.copy()

    def sole_pose(self, side: str) -> tuple[np.ndarray, float]:
        """((x, y) [m], yaw [rad]) of a sole by the odometry and the encoders."""
        p = self.odometry.sole_world(side)
        yaw = self._yaw.get(side)  # once per update
        if yaw is None:
            yaw = self._yaw[side] = sole_yaw(self.d.oMf[self.sole[side]].rotation)
        return p[:2], yaw

    def support_point(self, ph: G.Phase) -> tuple[np.ndarray, np.ndarray, str | None]:
        """(planned, measured) support point (2,) the DCM is taken relative to: the stance sole (single and double
        support, the side the ZMP moves to), else the middle of the soles; and that side (None standing)."""
        anchor = ph.to if ph.kind in ("ss", "ds") else None
        if anchor is not None:
            return ph.feet[anchor][:2], self.odometry.sole_world(anchor)[:2], anchor
        off_meas = 0.5 * (self.odometry.sole_world("left")[:2] + self.odometry.sole_world("right")[:2])
        return G.mid(ph.feet), off_meas, None
