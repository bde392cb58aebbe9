"""Safety layer on the in-process robot: what reaches the motors is always finite, inside
the limits and rate-limited; stale commands, e-stop and falls end in damping."""

from __future__ import annotations

import numpy as np
import pytest

from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd
from g1_stack.robot.mujoco_backend import MujocoRobot
from g1_stack.robot.safety import SafetyConfig, SafetyLayer
from g1_stack.sim.scene import FlatParams, generate_scene
from g1_stack.sim.world import build_world
from models.g1 import constants as C


class Recorder:
    """A Robot that records what it is sent (wrapping the simulator)."""

    def __init__(self, robot):
        self.robot, self.sent = robot, []

    def read(self):
        return self.robot.read()

    def write(self, cmd):
        self.sent.append(cmd)
        self.robot.write(cmd)

    def advance(self, dt):
        self.robot.advance(dt)

    @property
    def time_s(self):
        return self.robot.time_s


@pytest.fixture(scope="module")
def world():
    return build_world(generate_scene("flat", FlatParams(), 0))


def hold_cmd(q, kp=None, kd=None) -> LowCmd:
    cmd = LowCmd()
    m = cmd.motor_cmd
    m.mode[:29] = MOTOR_MODE_ENABLED
    m.q[:29] = q
    m.kp[:29] = C.default_kp() if kp is None else kp
    m.kd[:29] = C.default_kd() if kd is None else kd
    return cmd


def make(world, **cfg):
    rec = Recorder(MujocoRobot(world))
    return rec, SafetyLayer(rec, SafetyConfig(**cfg))


def test_nan_rejected_limits_clipped_and_rate_limited(world):
    rec, safe = make(world, gain_ramp_s=0.0)
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    bad = hold_cmd(q0)
    bad.motor_cmd.q[3] = np.nan
    n = len(rec.sent)
    safe.write(bad)
    assert len(rec.sent) == n, "a NaN command must not reach the robot"
    assert safe.counts["rejected_nonfinite"] == 1
    far = hold_cmd(q0 + 5.0)  # far outside the limits and a huge jump
    far.motor_cmd.tau[:29] = 1e4
    far.motor_cmd.kp[:29] = 1e5
    safe.advance(0.002)
    safe.write(far)
    out = rec.sent[-1].motor_cmd
    hi = np.array([j.q_max_rad for j in C.JOINTS])
    assert np.all(out.q[:29] <= hi + 1e-6)
    assert np.all(np.abs(out.q[:29] - q0) <= 12.0 * 0.002 + 1e-5), "targets move at most rate * dt"
    assert np.all(np.abs(out.tau[:29]) <= np.array([j.tau_max_nm for j in C.JOINTS]) + 1e-4)
    assert np.all(out.kp[:29] <= 500.0)
    for k in ("q_clipped", "rate_limited", "tau_clipped", "gain_clipped"):
        assert safe.counts[k] >= 1, k


def test_watchdog_goes_to_damping_within_its_time_then_ramps_back(world):
    rec, safe = make(world, watchdog_s=0.1, gain_ramp_s=0.5)
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    t_last = safe.time_s
    while safe.counts["watchdog_damping"] == 0:  # no more commands from the stack
        safe.advance(0.002)
        assert safe.time_s - t_last < 0.1 + 0.005, "damping must come within watchdog_s"
    assert rec.sent[-1].motor_cmd.kp[:29].max() == 0.0
    assert np.all(rec.sent[-1].motor_cmd.kd[:29] == 3.0)
    safe.read()
    safe.write(hold_cmd(q0))  # the stack comes back: gains ramp in, not a snap to full kp
    kp = rec.sent[-1].motor_cmd.kp[:29]
    assert np.all(kp < 0.05 * np.array(C.default_kp()))
    for _ in range(300):
        safe.advance(0.002)
        safe.read()
        safe.write(hold_cmd(q0))
    np.testing.assert_allclose(rec.sent[-1].motor_cmd.kp[:29], C.default_kp(), rtol=1e-5)


def test_estop_latches_damping(world):
    rec, safe = make(world)
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    safe.estop("test")
    safe.write(hold_cmd(q0))
    assert rec.sent[-1].motor_cmd.kp[:29].max() == 0.0 and safe.estopped
    assert safe.counts["estop_damping"] == 1


def test_fall_detected_from_imu_goes_to_damping(world):
    rec, safe = make(world)
    robot = rec.robot
    robot.data.qpos[3:7] = [np.cos(0.6), np.sin(0.6), 0, 0]  # 1.2 rad roll
    import mujoco
    mujoco.mj_forward(robot.model, robot.data)
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    assert safe.fallen and safe.counts["fall_damping"] == 1
    assert rec.sent[-1].motor_cmd.kp[:29].max() == 0.0
