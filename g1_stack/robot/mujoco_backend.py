"""In-process MuJoCo backend of the Robot interface.

It reproduces the G1's motor drivers: at every 2 ms physics step each enabled motor applies

    tau = tau_ff + kp (q* - q) + kd (dq* - dq),   clamped to +-tau_max (actuatorfrcrange)

from the latest LowCmd, with q and dq read from the joint itself. A LowCmd holding NaN/Inf
or negative gains is rejected whole (counted in ``rejected_cmds``); the drivers keep the
previous command, so bad input never reaches the physics.

MuJoCo's accelerometer is ideal; ``acc_bias_mps2`` and ``acc_noise_mps2`` give it a constant bias and white noise
(per sample, seeded) for checking estimators that use it against a MEMS-like sensor.
"""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np
import pinocchio as pin

from models.g1 import constants as C
from models.g1.model import IMU_ACC_SENSOR, IMU_GYRO_SENSOR, IMU_QUAT_SENSOR

from ..sim.world import World, place_robot
from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState

NM = C.NUM_MOTORS


def motor_law(tau_ff, kp, kd, q_des, dq_des, q, dq, tau_max):
    """Unitree motor-driver law, clamped. All arrays (n,), SI units. Returns (tau, clamped mask)."""
    tau = tau_ff + kp * (q_des - q) + kd * (dq_des - dq)
    clamped = np.abs(tau) > tau_max
    return np.clip(tau, -tau_max, tau_max), clamped


class MujocoRobot:
    """The simulated G1. Ground truth stays in ``data``; controllers only see ``read()``."""

    physics_dt_s = 0.002

    def __init__(self, world: World, mode_machine: int = C.MODE_MACHINE_G1_29DOF,
                 acc_bias_mps2=(0.0, 0.0, 0.0), acc_noise_mps2: float = 0.0, noise_seed: int = 0, perturb=None):
        """``perturb`` (``PerturbConfig``): driver latency, IMU bias, encoder noise of a robot unlike the model."""
        self.world = world
        self.perturb = perturb
        self._pending: deque = deque()  # (step at which it reaches the drivers, the command's fields)
        self.acc_bias = np.asarray(acc_bias_mps2, float).reshape(3)
        self.acc_noise = float(acc_noise_mps2)
        self._rng = np.random.default_rng(noise_seed)
        self.model = world.model
        if abs(self.model.opt.timestep - self.physics_dt_s) > 1e-12:
            raise ValueError(f"physics timestep must be {self.physics_dt_s} s, model has {self.model.opt.timestep}")
        self.data = mujoco.MjData(self.model)
        t = world.joints
        self._qadr, self._vadr, self._ctrl = t.mj_qpos, t.mj_qvel, t.mj_ctrl
        self._motor = t.motor
        self.tau_max = np.array([C.JOINTS[m].tau_max_nm for m in self._motor])
        self._tau_scale = self._gain_scale = None  # per-motor driver errors of a perturbed robot
        if perturb is not None:
            rng = np.random.default_rng([noise_seed, 36])
            n = len(self._motor)
            self.tau_max = self.tau_max * (1.0 - perturb.torque_limit_derate_pct / 100.0)
            if perturb.torque_scale_pct > 0:
                self._tau_scale = 1.0 + rng.uniform(-perturb.torque_scale_pct, perturb.torque_scale_pct, n) / 100.0
            if perturb.gain_scale_pct > 0:
                self._gain_scale = 1.0 + rng.uniform(-perturb.gain_scale_pct, perturb.gain_scale_pct, n) / 100.0
        self.mode_machine = mode_machine
        s = self.model.sensor
        self._sens = {k: (self.model.sensor_adr[s(n).id], self.model.sensor_dim[s(n).id])
                      for k, n in (("quat", IMU_QUAT_SENSOR), ("gyro", IMU_GYRO_SENSOR), ("acc", IMU_ACC_SENSOR))}
        self.rejected_cmds = 0
        self.reject_reasons: list[str] = []
        self.clamp_steps = 0  # physics steps where at least one motor hit its torque limit
        self.tick = 0
        self._tau_applied = np.zeros(NM)
        self.reset()

    # -- Robot interface ---------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def reset(self, qpos_robot: np.ndarray | None = None) -> None:
        place_robot(self.world, self.data, qpos_robot)
        self._enabled = np.zeros(NM, dtype=bool)
        self._q_des = np.zeros(NM)
        self._dq_des = np.zeros(NM)
        self._tau_ff = np.zeros(NM)
        self._kp = np.zeros(NM)
        self._kd = np.zeros(NM)
        self._pending.clear()
        self.tick = 0

    def write(self, cmd: LowCmd) -> None:
        m = cmd.motor_cmd
        sl = self._motor
        fields = {"q": m.q[sl], "dq": m.dq[sl], "tau": m.tau[sl], "kp": m.kp[sl], "kd": m.kd[sl]}
        bad = [k for k, v in fields.items() if not np.all(np.isfinite(v))]
        if bad or np.any(fields["kp"] < 0) or np.any(fields["kd"] < 0):
            self.rejected_cmds += 1
            why = f"non-finite {', '.join(bad)}" if bad else "negative kp/kd"
            if len(self.reject_reasons) < 20:
                self.reject_reasons.append(f"t={self.time_s:.3f}s: LowCmd rejected ({why}); holding previous command")
            return
        fields["enabled"] = m.mode[sl] == MOTOR_MODE_ENABLED
        if self.perturb is not None and self.perturb.motor_latency_steps > 0:
            self._pending.append((self.tick + self.perturb.motor_latency_steps, {k: v.copy() for k, v in fields.items()}))
            return
        self._take(fields)

    def _take(self, fields: dict) -> None:
        self._enabled = fields["enabled"]
        self._q_des = fields["q"].astype(float)
        self._dq_des = fields["dq"].astype(float)
        self._tau_ff = fields["tau"].astype(float)
        self._kp = fields["kp"].astype(float)
        self._kd = fields["kd"].astype(float)

    def advance(self, dt_s: float) -> None:
        n = max(1, int(round(dt_s / self.physics_dt_s)))
        for _ in range(n):
            self.step()

    def step(self) -> None:
        """One physics step with the motor law evaluated on the current joint state."""
        d = self.data
        while self._pending and self._pending[0][0] <= self.tick:  # late commands reach the drivers
            self._take(self._pending.popleft()[1])
        q, dq = d.qpos[self._qadr], d.qvel[self._vadr]
        kp, kd = self._kp, self._kd
        if self._gain_scale is not None:  # the drivers apply gains other than those sent
            kp, kd = kp * self._gain_scale, kd * self._gain_scale
        tau, clamped = motor_law(self._tau_ff, kp, kd, self._q_des, self._dq_des, q, dq, self.tau_max)
        if self._tau_scale is not None:  # the torque the motor makes for the current the driver drives
            tau = np.clip(tau * self._tau_scale, -self.tau_max, self.tau_max)
        tau = np.where(self._enabled, tau, 0.0)
        if clamped.any():
            self.clamp_steps += 1
        self._tau_applied = tau
        d.ctrl[self._ctrl] = tau
        mujoco.mj_step(self.model, d)
        self.tick += 1

    def read(self) -> LowState:
        d = self.data
        st = LowState(mode_pr=C.MODE_PR_PITCH_ROLL, mode_machine=self.mode_machine, tick=self.tick * 2)
        ms = st.motor_state
        sl = self._motor
        ms.mode[sl] = self._enabled.astype(np.uint8)
        ms.q[sl] = d.qpos[self._qadr]
        ms.dq[sl] = d.qvel[self._vadr]
        ms.ddq[sl] = d.qacc[self._vadr]
        ms.tau_est[sl] = self._tau_applied
        imu = st.imu_state
        a, n = self._sens["quat"]
        imu.quaternion[:] = d.sensordata[a:a + n]
        a, n = self._sens["gyro"]
        imu.gyroscope[:] = d.sensordata[a:a + n]
        a, n = self._sens["acc"]
        imu.accelerometer[:] = d.sensordata[a:a + n] + self.acc_bias
        if self.acc_noise > 0:
            imu.accelerometer[:] += self._rng.normal(0.0, self.acc_noise, 3)
        if self.perturb is not None:
            self._perturb_state(st)
        w, x, y, z = imu.quaternion.astype(float)
        imu.rpy[:] = pin.rpy.matrixToRpy(pin.Quaternion(w, x, y, z).toRotationMatrix())
        return st

    def _perturb_state(self, st: LowState) -> None:
        """A robot's sensors, not the model's: gyro bias, an IMU mounted off by a small tilt, encoder noise."""
        p, imu = self.perturb, st.imu_state
        imu.gyroscope[:] += np.asarray(p.imu_gyro_bias_rad_s, np.float32)
        if any(p.imu_tilt_bias_rad):
            # an IMU mounted turned by Rm from the pelvis: it reports its own frame's orientation R Rm, and its
            # gyro and accelerometer in that frame (Rm^T times the pelvis frame's)
            Rm = pin.rpy.rpyToMatrix(*p.imu_tilt_bias_rad, 0.0)
            w, x, y, z = imu.quaternion.astype(float)
            q = pin.Quaternion(w, x, y, z) * pin.Quaternion(Rm)
            imu.quaternion[:] = [q.w, q.x, q.y, q.z]
            imu.gyroscope[:] = Rm.T @ imu.gyroscope.astype(float)
            imu.accelerometer[:] = Rm.T @ imu.accelerometer.astype(float)
        if p.encoder_noise_rad > 0:
            st.motor_state.q[self._motor] += self._rng.normal(0.0, p.encoder_noise_rad, len(self._motor))
