"""What every walking phase drives: this stack's walking controller behind its command limiter (``Walker``), or, in
high-level mode, the robot's own loco controller fed the same limited velocities over its RPC (``LocoWalker``)."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from control.estimation import BaseEstimate
from control.kinematics import build_pin_model, joints_to_pin
from control.locomotion.commands import CommandLimiter
from control.locomotion.walking import WalkingController
from models.g1 import constants as C
from models.g1.messages import LowCmd, LowState


class Walker:
    """``step(want, ...)``: the wanted (vx, vy, wz) in the heading frame through the ruckig limiter to the walker."""

    def __init__(self, ep, walking_cfg, limits_cfg):
        self.ctrl = WalkingController(build_pin_model(), ep.world.joints, ep.dt, walking_cfg)
        self.limiter = CommandLimiter(ep.dt, limits_cfg)
        self.tick_s: list[float] = []  # the wall time of each controller tick

    def reset(self, state: LowState, start_xy_yaw) -> None:
        self.ctrl.reset(state, start_xy_yaw)

    @property
    def estimate(self):
        """The controller's own base estimate after its last tick (None before the first)."""
        return self.ctrl.estimate

    @property
    def standing(self) -> bool:
        return self.ctrl.standing

    def set_com_height(self, z: float | None) -> None:
        """Stand taller or lower (None: the walking height), e.g. to look over a table."""
        self.ctrl.set_com_height(z)

    @property
    def com_height_reached(self) -> bool:
        return self.ctrl.com_height_reached

    def step(self, want: np.ndarray, state: LowState, t: float) -> LowCmd:
        t0 = time.perf_counter()
        self.ctrl.set_command(*self.limiter.update(want))
        cmd = self.ctrl.step(state, t)
        self.tick_s.append(time.perf_counter() - t0)
        return cmd

    def tick_ms(self) -> dict | None:
        """The controller's tick (limiter and walker) in wall-clock ms: median, p99, max; None before 100 ticks."""
        if len(self.tick_s) < 100:
            return None
        a = np.array(self.tick_s) * 1e3
        return {"median": round(float(np.median(a)), 3), "p99": round(float(np.percentile(a, 99)), 3),
                "max": round(float(a.max()), 3), "ticks": len(a)}

    def stop(self) -> None:
        """The walking is over (another controller takes the robot)."""


class LocoWalker:
    """High-level mode: the limited velocities go to the robot's loco controller (``SetVelocity``, re-sent every
    0.2 s); the estimate is the robot's own odometry (``rt/odommodestate``: position, velocity, IMU) with the joint
    angles of LowState. ``step`` returns damping at the measured angles for the arms' ``rt/arm_sdk`` stream, whose
    weight stays 0 until the reach engages it, so the robot's controller keeps the whole body."""

    STILL_M_S, STILL_S = 0.03, 0.5  # standing: the odometry slower than this for this long, nothing commanded

    def __init__(self, ep, limits_cfg):
        self.robot, self.table = ep.backend, ep.world.joints
        self.limiter = CommandLimiter(ep.dt, limits_cfg)
        self.streamer = self.robot.velocity_streamer()
        self.estimate: BaseEstimate | None = None
        self._slots = np.asarray(self.table.motor)
        self._still_since: float | None = None
        self._last_cmd = np.zeros(3)
        self.com_height_reached = True  # the robot's controller keeps its own height

    def reset(self, state: LowState, start_xy_yaw) -> None:
        self._update(state)

    @property
    def standing(self) -> bool:
        return self._still_since is not None and self.robot.time_s - self._still_since >= self.STILL_S

    def set_com_height(self, z: float | None) -> None:
        """The robot's loco controller keeps its own height: looking tall is not available."""

    def step(self, want: np.ndarray, state: LowState, t: float) -> LowCmd:
        v = np.asarray(self.limiter.update(want), float)
        self.streamer.set(*v)
        self._last_cmd = v
        est = self._update(state)
        speed = float(np.linalg.norm(est.v[0:2])) if est is not None else 0.0
        moving = speed > self.STILL_M_S or np.abs(v).max() > 1e-3
        self._still_since = None if moving else (t if self._still_since is None else self._still_since)
        q = state.motor_state.q[self._slots].astype(np.float32)
        return LowCmd.damping(np.where(np.isfinite(q), q, 0.0), 1.0, self._slots,
                              mode_machine=C.MODE_MACHINE_G1_29DOF)

    def stop(self) -> None:
        self.robot.stop_walking()

    def _update(self, state: LowState) -> BaseEstimate | None:
        odom = self.robot.odometry()
        if odom is None:
            return self.estimate
        ms = state.motor_state
        q_m, dq_m = ms.q[self._slots].astype(float), ms.dq[self._slots].astype(float)
        quat = np.asarray(odom.imu_state.quaternion, float)
        quat = quat / np.linalg.norm(quat)
        q = joints_to_pin(self.table, q_m, np.asarray(odom.position, float), quat)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)  # wxyz, as the IMU reports it
        R = R.reshape(3, 3)
        v = np.zeros(35)
        v[0:3] = R.T @ np.asarray(odom.velocity, float)  # Pinocchio's base velocity is in the base frame
        v[3:6] = np.asarray(odom.imu_state.gyroscope, float)
        v[self.table.pin_v] = dq_m
        self.estimate = BaseEstimate(q, v, q_m, dq_m)
        return self.estimate
