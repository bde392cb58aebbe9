"""LowCmd / LowState, field for field Unitree's ``unitree_hg`` messages.

Unitree's IDL has ``motor_cmd: MotorCmd_[35]`` and ``motor_state: MotorState_[35]``, arrays
of structs. Here each is a struct of arrays (``MotorCmds.q`` is the 35 ``MotorCmd_.q``
values), with the same field names, element types and slot order, so one vectorised
operation fills all motors and the DDS bridge converts slot by slot. Slots 29..34 are
unused on the 29-DoF G1, except ``rt/arm_sdk``'s blend weight in ``motor_cmd[29].q``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from models.g1.constants import MODE_PR_PITCH_ROLL, NUM_MOTOR_SLOTS

N = NUM_MOTOR_SLOTS
MOTOR_MODE_DISABLED = 0  # zero torque
MOTOR_MODE_ENABLED = 1  # the driver applies tau + kp (q - q_meas) + kd (dq - dq_meas)


def _f32(n=N):
    return field(default_factory=lambda: np.zeros(n, dtype=np.float32))


@dataclass
class MotorCmds:
    """The 35 ``MotorCmd_`` of a LowCmd: targets [rad, rad/s], feed-forward torque [N m], gains."""

    mode: np.ndarray = field(default_factory=lambda: np.zeros(N, dtype=np.uint8))
    q: np.ndarray = _f32()
    dq: np.ndarray = _f32()
    tau: np.ndarray = _f32()
    kp: np.ndarray = _f32()
    kd: np.ndarray = _f32()
    reserve: np.ndarray = field(default_factory=lambda: np.zeros(N, dtype=np.uint32))


@dataclass
class LowCmd:
    """``unitree_hg::msg::dds_::LowCmd_``."""

    mode_pr: int = 0
    mode_machine: int = 0
    motor_cmd: MotorCmds = field(default_factory=MotorCmds)
    reserve: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=np.uint32))
    crc: int = 0

    def copy(self) -> "LowCmd":
        return copy.deepcopy(self)

    @classmethod
    def damping(cls, q: np.ndarray, kd: float, slots: np.ndarray, enabled: bool = True,
                mode_machine: int = 0) -> "LowCmd":
        """Unitree's damping: kp 0, ``kd`` at the angles ``q`` on ``slots`` (disabled: zero torque)."""
        cmd = cls(mode_pr=MODE_PR_PITCH_ROLL, mode_machine=mode_machine)
        m = cmd.motor_cmd
        m.mode[slots] = MOTOR_MODE_ENABLED if enabled else MOTOR_MODE_DISABLED
        m.q[slots] = q
        m.kd[slots] = kd
        return cmd


@dataclass
class IMUState:
    """``IMUState_``: quaternion wxyz, gyroscope [rad/s] and accelerometer [m/s^2] in the IMU frame."""

    quaternion: np.ndarray = field(default_factory=lambda: np.array([1, 0, 0, 0], dtype=np.float32))
    gyroscope: np.ndarray = _f32(3)
    accelerometer: np.ndarray = _f32(3)
    rpy: np.ndarray = _f32(3)
    temperature: int = 0


@dataclass
class MotorStates:
    """The 35 ``MotorState_`` of a LowState: q [rad], dq [rad/s], ddq [rad/s^2], tau_est [N m]."""

    mode: np.ndarray = field(default_factory=lambda: np.zeros(N, dtype=np.uint8))
    q: np.ndarray = _f32()
    dq: np.ndarray = _f32()
    ddq: np.ndarray = _f32()
    tau_est: np.ndarray = _f32()
    temperature: np.ndarray = field(default_factory=lambda: np.zeros((N, 2), dtype=np.int16))
    vol: np.ndarray = _f32()
    sensor: np.ndarray = field(default_factory=lambda: np.zeros((N, 2), dtype=np.uint32))
    motorstate: np.ndarray = field(default_factory=lambda: np.zeros(N, dtype=np.uint32))
    reserve: np.ndarray = field(default_factory=lambda: np.zeros((N, 4), dtype=np.uint32))


@dataclass
class LowState:
    """``unitree_hg::msg::dds_::LowState_``."""

    version: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.uint32))
    mode_pr: int = 0
    mode_machine: int = 0
    tick: int = 0
    imu_state: IMUState = field(default_factory=IMUState)
    motor_state: MotorStates = field(default_factory=MotorStates)
    wireless_remote: np.ndarray = field(default_factory=lambda: np.zeros(40, dtype=np.uint8))
    reserve: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=np.uint32))
    crc: int = 0
