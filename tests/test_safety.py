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


def _wire_ok(cmd: LowCmd, safe: SafetyLayer) -> None:
    """What a wire listener asserts on every command: all 35 slots finite, gains within each joint's cap, the slots
    beyond the 29 motors empty."""
    m = cmd.motor_cmd
    fields = np.stack([m.q, m.dq, m.tau, m.kp, m.kd])
    assert np.isfinite(fields).all(), "NaN or Inf on the wire"
    assert np.all(m.kp[:29] <= safe.kp_cap + 1e-3) and np.all(m.kd[:29] <= safe.kd_cap + 1e-3)
    assert not fields[:, 29:].any() and not m.mode[29:].any()


def test_a_stream_of_rejected_commands_is_not_fresh_for_the_watchdog(world):
    """Valid, then nothing but NaN commands: none reaches the robot, and damping comes within watchdog_s of the
    last valid one (rejected commands do not refresh the watchdog)."""
    rec, safe = make(world, watchdog_s=0.1, gain_ramp_s=0.0)
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    t_valid, n_valid = safe.time_s, len(rec.sent)
    bad = hold_cmd(q0)
    bad.motor_cmd.kp[5] = np.nan
    while safe.counts["watchdog_damping"] == 0:
        safe.advance(0.002)
        safe.read()
        safe.write(bad)
        assert safe.time_s - t_valid <= 0.1 + 0.004
    assert len(rec.sent) > n_valid and all(c.motor_cmd.kp[:29].max() == 0.0 for c in rec.sent[n_valid:])
    assert safe.counts["rejected_nonfinite"] >= 40
    for c in rec.sent:
        _wire_ok(c, safe)


def test_an_invalid_joint_state_never_reaches_the_wire_and_a_run_of_them_latches_damping(world):
    """A NaN angle on one motor at the start (and an absurd speed on another): the controller sees the last valid
    value (0 before any), that motor goes out in damping, nothing NaN is sent; once the state is valid again the motor
    is commanded as asked. 25 invalid states in a row latch damping."""
    rec, safe = make(world, gain_ramp_s=0.0)
    robot = rec.robot
    real_read = robot.read

    def bad_read(nan_motor=3, fast_motor=8):
        st = real_read()
        st.motor_state.q[nan_motor] = np.nan
        st.motor_state.dq[fast_motor] = 1e4
        return st

    rec.read = bad_read
    st = safe.read()
    assert np.isfinite(st.motor_state.q[:29]).all() and st.motor_state.q[3] == 0.0
    assert abs(st.motor_state.dq[8]) < 1.0
    q0 = real_read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    out = rec.sent[-1].motor_cmd
    assert out.kp[3] == 0.0 and out.kp[8] == 0.0 and out.kd[3] > 0 and out.kp[0] == C.default_kp()[0]
    assert safe.counts["state_invalid"] == 1 and not safe.faulted
    rec.read = real_read
    for _ in range(5):
        safe.advance(0.002)
        safe.read()
        safe.write(hold_cmd(q0))
    assert rec.sent[-1].motor_cmd.kp[3] == C.default_kp()[3]
    rec.read = bad_read
    for _ in range(25):
        safe.advance(0.002)
        safe.read()
        safe.write(hold_cmd(q0))
    assert safe.faulted and safe.counts["state_fault"] == 1
    assert rec.sent[-1].motor_cmd.kp[:29].max() == 0.0
    for c in rec.sent:
        _wire_ok(c, safe)


def test_disabled_motors_and_the_spare_slots_go_out_empty_and_gains_are_capped_per_joint(world):
    """A disabled motor with NaN gains, kp 1e9 in slot 30 and kp 500 on a wrist: the disabled motor and slots 29-34
    go out as zeros, the wrist's kp stops at its cap (5 N m / 0.1 rad = 50), the hip's at the global 500."""
    rec, safe = make(world, gain_ramp_s=0.0)
    q0 = safe.read().motor_state.q[:29].copy()
    cmd = hold_cmd(q0)
    m = cmd.motor_cmd
    m.mode[10] = 0
    m.kp[10] = m.kd[10] = m.dq[10] = np.nan
    m.kp[30], m.q[31], m.mode[32] = 1e9, 3.0, 1
    m.kp[20] = m.kp[0] = 5000.0
    safe.write(cmd)
    out = rec.sent[-1].motor_cmd
    assert out.mode[10] == 0 and out.kp[10] == out.kd[10] == out.dq[10] == out.q[10] == 0.0
    assert out.kp[20] == pytest.approx(50.0) and out.kp[0] == pytest.approx(500.0)
    assert safe.counts["gain_clipped"] == 1
    _wire_ok(rec.sent[-1], safe)


@pytest.mark.parametrize("mask, held", [(0xFFFFFFFF, True), (0x1, False)])
def test_a_motor_reporting_error_bits_is_held_in_damping_then_the_run_latches(world, mask, held):
    """motorstate bit 2 set on motor 7: held in damping and, after max_bad_states states, damping latched; a mask
    without that bit lets it through."""
    rec, safe = make(world, gain_ramp_s=0.0, max_bad_states=5, motor_error_mask=mask)
    real_read = rec.robot.read

    def faulty():
        st = real_read()
        st.motor_state.motorstate[7] = 0x4
        return st

    rec.read = faulty
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    out = rec.sent[-1].motor_cmd
    assert (out.kp[7] == 0.0) == held and out.kp[8] == C.default_kp()[8]
    for _ in range(6):
        safe.advance(0.002)
        safe.read()
        safe.write(hold_cmd(q0))
    assert safe.faulted == held and (safe.counts.get("state_fault", 0) == 1) == held
    if held:
        assert (rec.sent[-1].motor_cmd.kp[:29] == 0).all(), "latched: every motor damped"
    _wire_ok(rec.sent[-1], safe)


def test_a_motor_reporting_over_its_temperature_is_held_in_damping(world):
    rec, safe = make(world, gain_ramp_s=0.0, max_motor_temperature_c=90.0)
    real_read = rec.robot.read

    def hot():
        st = real_read()
        st.motor_state.temperature[4] = (95, 60)
        return st

    rec.read = hot
    q0 = safe.read().motor_state.q[:29].copy()
    safe.write(hold_cmd(q0))
    out = rec.sent[-1].motor_cmd
    assert out.kp[4] == 0.0 and out.kd[4] > 0 and out.kp[5] == C.default_kp()[5]
    assert safe.counts["state_invalid"] == 1
