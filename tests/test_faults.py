"""Fault injection over loopback: what reaches the motors, measured on the wire.

A fake robot on a private DDS domain publishes ``rt/lowstate`` at 500 Hz with whatever ticks and joint angles a test
asks for (the faults) and records every ``rt/lowcmd`` it receives; the stack's DDS backend and safety layer drive it
as they would a G1. Every test ends by asserting over all it received: nothing NaN, no gain over its joint's cap,
the spare slots empty, no target step beyond the rate limit.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from g1_stack.bridge import codec, idl
from g1_stack.bridge.dds import TOPIC_LOWSTATE, BytesWriter, participant
from g1_stack.bridge.dds_robot import DdsRobot, RobotFault, RobotNotAnswering
from g1_stack.robot.safety import SafetyConfig, SafetyLayer
from models.g1 import constants as C
from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState

from .bridge_helpers import WireListener, private_domain

pytestmark = pytest.mark.serial  # real time over loopback: run alone (make test's second phase)

class _NullRobot:
    """Enough of a robot to build a safety layer for its caps."""

    time_s = 0.0


STAND_Q = np.array([C.STAND_JOINT_POS.get(j.name, 0.0) for j in C.JOINTS], np.float32)


class FakeRobot:
    """Publishes LowState at ``rate_hz`` (tick += 2 ms each) from a thread; ``tick_fn(k)`` overrides the tick of
    message k, ``q_fn(k, q)`` the joint angles; records rt/lowcmd (``wire``)."""

    def __init__(self, domain: int, rate_hz: float = 500.0):
        self.domain = domain
        self.dp = participant(domain, "lo")
        self.w = BytesWriter(self.dp, TOPIC_LOWSTATE, idl.LowState_)
        self.wire = WireListener(self.dp)
        self.rate_hz, self.k, self.tick = rate_hz, 0, 100000
        self.tick_fn = self.q_fn = None
        self.paused = False
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._loop, daemon=True)
        self._th.start()

    def state(self) -> LowState:
        st = LowState(mode_machine=C.MODE_MACHINE_G1_29DOF)
        st.imu_state.quaternion[:] = (1.0, 0.0, 0.0, 0.0)
        st.motor_state.q[:29] = STAND_Q
        st.motor_state.mode[:29] = 1
        return st

    def _loop(self) -> None:
        period = 1.0 / self.rate_hz
        t_next = time.monotonic()
        while not self._stop.is_set():
            t_next += period
            if not self.paused:
                st = self.state()
                self.tick += 2
                st.tick = self.tick_fn(self.k, self.tick) if self.tick_fn else self.tick
                if self.q_fn:
                    self.q_fn(self.k, st.motor_state.q)
                self.w.write(codec.encode_lowstate_with_crc(st))
                self.k += 1
            time.sleep(max(0.0, t_next - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        self._th.join(timeout=1.0)
        self.wire.close()


# a fresh private domain per test (DDS domains end at 232): from this process's offset round the block 120-232, so
# any offset leaves a domain for each of the file's tests
_DOMAINS = itertools.islice(itertools.cycle(range(120, 233)), private_domain() % 100, None)


@pytest.fixture
def fake():
    """The fake robot; after the test, whatever it received is checked against the wire guarantees (the default
    safety config's caps)."""
    robot = FakeRobot(next(_DOMAINS))
    yield robot
    robot.close()
    caps = SafetyLayer(_NullRobot(), SafetyConfig())
    robot.wire.assert_safe(caps.kp_cap, caps.kd_cap)


def _hold(q=STAND_Q) -> LowCmd:
    cmd = LowCmd()
    m = cmd.motor_cmd
    m.mode[:29] = MOTOR_MODE_ENABLED
    m.q[:29] = q
    m.kp[:29] = C.default_kp()
    m.kd[:29] = C.default_kd()
    return cmd


def _stack(fake: FakeRobot, **cfg) -> tuple[DdsRobot, SafetyLayer]:
    raw = DdsRobot(fake.domain, "lo")
    return raw, SafetyLayer(raw, SafetyConfig(**{"gain_ramp_s": 0.0, "watchdog_s": 0.1, **cfg}))


def _drive(safe: SafetyLayer, seconds: float, cmd_fn=lambda k: _hold()) -> None:
    t_end = safe.time_s + seconds
    k = 0
    while safe.time_s < t_end:
        safe.read()
        c = cmd_fn(k)
        if c is not None:
            safe.write(c)
        safe.advance(0.002)
        k += 1


def _damped_within_watchdog(fake: FakeRobot, t0: float, wait_s: float | None = None) -> float:
    """After ``wait_s`` (if given), the first damping command on the wire after ``t0``: it must come within the
    watchdog (0.1 s) plus 20 ms. Returns its time."""
    if wait_s is not None:
        time.sleep(wait_s)
    t_damp = fake.wire.first_damping_after(t0)
    assert t_damp is not None and t_damp - t0 <= 0.1 + 0.02, t_damp and t_damp - t0
    return t_damp


def _wire_safe(fake: FakeRobot, safe: SafetyLayer) -> None:
    time.sleep(0.05)
    assert fake.wire.assert_safe(safe.kp_cap, safe.kd_cap) > 0


def _publisher(fake: FakeRobot, topic: str, typ, encode, period_s: float, readers: int = 0):
    """A second writer on ``topic`` (another robot, another controller) from a thread, started once ``readers``
    readers have discovered it (the fault begins with its first sample); returns its stop()."""
    w = BytesWriter(fake.dp, topic, typ)
    t_end = time.monotonic() + 3.0
    while w.matched() < readers and time.monotonic() < t_end:
        time.sleep(0.005)
    stop = threading.Event()

    def loop():
        while not stop.wait(period_s):
            w.write(encode())

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    return lambda: (stop.set(), th.join())


def _stale_lowstate(fake: FakeRobot):
    st = fake.state()
    st.tick = 7
    return codec.encode_lowstate_with_crc(st)


def test_a_stalled_or_dead_controller_thread_is_damped_by_the_backends_own_watchdog(fake):
    """The controller stops writing (its thread sleeps, then is gone): damping on the wire within watchdog_s + 20 ms,
    as a stream, from the backend's own thread."""
    raw, safe = _stack(fake)
    try:
        _drive(safe, 0.3)
        t_damp = _damped_within_watchdog(fake, time.monotonic(), 0.5)  # stalled
        assert len(fake.wire.since(t_damp)) >= 50 and raw.watchdog_trips >= 50
        th = threading.Thread(target=_drive, args=(safe, 0.2))  # a controller thread that runs, then dies
        th.start()
        th.join()
        _damped_within_watchdog(fake, time.monotonic(), 0.3)
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_the_watchdog_leaves_the_robot_alone_until_the_controller_first_writes(fake):
    """Before the stack's first command the robot is held by whatever held it (its own controller, the damping
    prelude): the watchdog sends nothing while the controller is still being built, then guards from then on."""
    raw, safe = _stack(fake)
    try:
        time.sleep(0.4)  # building the controller: no command yet
        assert len(fake.wire.since(0.0)) == 0 and raw.watchdog_trips == 0
        _drive(safe, 0.1)
        _damped_within_watchdog(fake, time.monotonic(), 0.3)
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_a_thousand_rejected_commands_in_a_row_end_in_damping_and_never_reach_the_wire(fake):
    raw, safe = _stack(fake)
    try:
        _drive(safe, 0.2)
        t0 = time.monotonic()
        n0 = len(fake.wire.got)

        def nan(k):
            c = _hold()
            c.motor_cmd.kp[k % 29] = np.nan
            return c

        _drive(safe, 2.0, nan)
        assert safe.counts["rejected_nonfinite"] >= 500
        t_damp = _damped_within_watchdog(fake, t0)
        after = fake.wire.got[n0:]
        assert after and all(c.motor_cmd.kp[:29].max() == 0.0 for t, c, _ in after if t >= t_damp)
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_a_nan_joint_angle_at_start_never_reaches_the_wire(fake):
    """A NaN angle in the first LowStates the stack reads (10 of them), then finite: the motor goes out damped (kp 0)
    at a finite angle while it is bad, then as commanded; nothing NaN is ever sent. (Longer than ``max_bad_states``
    in a row latches damping: tests/test_safety.py.)"""
    k0 = fake.k
    fake.q_fn = lambda k, q: q.__setitem__(3, np.nan) if k < k0 + 80 else None
    raw, safe = _stack(fake)
    try:
        while fake.k < k0 + 70:  # the stack reads the last NaN states
            time.sleep(0.002)
        _drive(safe, 1.0)
        assert safe.counts["state_invalid"] > 0 and not safe.faulted
        last = fake.wire.got[-1][1].motor_cmd
        assert last.kp[3] == pytest.approx(C.default_kp()[3]) and np.isfinite(last.q[3])
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_disabled_motors_and_spare_slots_never_carry_values(fake):
    raw, safe = _stack(fake)
    try:
        def bad(k):
            c = _hold()
            m = c.motor_cmd
            m.mode[10] = 0
            m.kp[10] = m.kd[10] = np.nan
            m.kp[30], m.q[33] = 1e9, 5.0
            return c

        _drive(safe, 0.3, bad)
        m = fake.wire.got[-1][1].motor_cmd
        assert m.kp[10] == 0 and m.kd[10] == 0 and not m.kp[29:].any() and not m.q[30:].any()
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_reordered_duplicated_and_jumping_ticks_never_jump_the_clock_or_a_target(fake):
    """Ticks ..., 100004, then 100003 (reordered), repeats, and a jump of 24.9 days: the stack's clock moves by at
    most MAX_TICK_STEP_MS per state, a command after them moves no joint beyond the rate limit, the faults are
    counted (a robot whose ticks keep stepping back is a RobotFault: 50 in a second)."""
    raw, safe = _stack(fake, max_target_rate_rad_s=12.0)
    k0 = fake.k + 100
    faults = {k0: lambda t: t - 3, k0 + 1: lambda t: t - 3, k0 + 2: lambda t: t - 2}
    # and from k0 + 100 on the robot's tick counts on from 24.9 days later (a jump, then steady)
    fake.tick_fn = lambda k, t: faults[k](t) if k in faults else (t + (1 << 31) - 5 if k >= k0 + 100 else t)
    try:
        t_host0, t_robot0 = time.monotonic(), safe.time_s
        _drive(safe, 0.6, lambda k: _hold(STAND_Q + (0.5 if k > 250 else 0.0)))
        assert safe.time_s - t_robot0 <= time.monotonic() - t_host0 + 0.15
        assert raw.clock_faults["backwards"] >= 1 and raw.clock_faults["jump"] == 1, raw.clock_faults
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_a_frozen_tick_is_a_robot_not_answering(fake):
    raw, safe = _stack(fake)
    try:
        _drive(safe, 0.2)
        frozen = fake.tick
        fake.tick_fn = lambda k, t: frozen
        with pytest.raises(RobotNotAnswering, match="no fresh tick"):
            _drive(safe, 2.0)
        _wire_safe(fake, safe)
    finally:
        raw.stop_watchdog()


def test_a_second_lowstate_publisher_is_a_robot_fault(fake):
    raw, safe = _stack(fake)
    stop = None
    try:
        _drive(safe, 0.1)
        stop = _publisher(fake, TOPIC_LOWSTATE, idl.LowState_, lambda: _stale_lowstate(fake), 0.002)
        with pytest.raises(RobotFault, match="writers publish rt/lowstate"):
            _drive(safe, 2.0)
    finally:
        if stop is not None:
            stop()
        raw.stop_watchdog()


# deploy with the reach's controller raising after a number of ticks (a bug in the controller), set by the
# environment: the exception path of deploy, run as it would be
_RAISING = """import os, runpy, sys
from g1_stack.tasks.phases.reach import Reach
n, command = [0], Reach.command
def raising(self, *a):
    n[0] += 1
    if n[0] > int(os.environ["G1_TEST_RAISE_AFTER"]):
        raise ZeroDivisionError("a bug in the controller")
    return command(self, *a)
Reach.command = raising
sys.argv = ["g1-stack"] + sys.argv[1:]
runpy.run_module("g1_stack.cli", run_name="__main__")
"""


def _deploy(domain: int, tmp_path, *extra, raise_after: int | None = None) -> subprocess.Popen:
    head = ["-m", "g1_stack.cli"] if raise_after is None else ["-c", _RAISING]
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONFAULTHANDLER": "1"}  # a crash prints every thread's stack
    if raise_after is not None:
        env["G1_TEST_RAISE_AFTER"] = str(raise_after)
    return subprocess.Popen([sys.executable, *head, "deploy", "scenarios/pregrasp_table.yaml",
                             "--domain", str(domain), "--iface", "lo", "--out", str(tmp_path), "--live", "--yes",
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_deploy_ended_by_a_signal_leaves_the_robot_damped_and_says_so(fake, tmp_path, sig, code):
    """deploy --live against the fake robot (its loco service absent: --takeover), ended by SIGTERM or SIGHUP while
    it drives the motors: damping on the wire within 20 ms of the signal plus the watchdog, held; deploy.json says
    how it ended; the exit status is 128 + the signal."""
    import json

    dom = fake.domain
    p = _deploy(dom, tmp_path, "--takeover")
    try:
        t_end = time.monotonic() + 90
        while sum(1 for _, c, _ in fake.wire.got if c.motor_cmd.kp[:29].max() > 0) < 200:
            assert time.monotonic() < t_end and p.poll() is None, p.communicate()[0][-3000:]
            time.sleep(0.05)
        t_sig = time.monotonic()
        p.send_signal(sig)
        out = p.communicate(timeout=60)[0]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == code, out[-3000:]
    t_damp = fake.wire.first_damping_after(t_sig)
    assert t_damp is not None and t_damp - t_sig <= 0.1 + 0.02, out[-2000:]
    rep = json.loads((tmp_path / "deploy.json").read_text())
    assert rep["ended_by"] == {signal.SIGTERM: "sigterm", signal.SIGHUP: "sighup"}[sig] and rep["exit_code"] == code
    assert rep["safety_config"]["watchdog_s"] == 0.1
    assert len(fake.wire.got) > 200  # the fixture checks every one of them



def _freeze_tick(f: FakeRobot) -> None:
    frozen = f.tick
    f.tick_fn = lambda k, t: frozen


def _go_silent(f: FakeRobot) -> None:
    f.paused = True


def _nan_joints(f: FakeRobot) -> None:
    f.q_fn = lambda k, q: q.__setitem__(slice(0, 29), np.nan)


# fault -> (inject(fake) -> its undo or None, how deploy.json says it ended, whether the stack also latches damping);
# no inject: the controller itself raises (RAISE_AFTER)
DEPLOY_FAULTS = {
    "frozen_tick": (_freeze_tick, "robot_not_answering", False),
    "robot_silent": (_go_silent, "robot_not_answering", False),
    "second_lowstate_publisher": (lambda f: _publisher(f, TOPIC_LOWSTATE, idl.LowState_, lambda: _stale_lowstate(f),
                                                       0.002, readers=1), "robot_fault", False),
    "another_command_writer": (lambda f: _publisher(f, "rt/lowcmd", idl.LowCmd_,
                                                    lambda: codec.encode_lowcmd_with_crc(_hold()), 0.01, readers=2),
                               "robot_fault", False),  # readers: the stack's and the fixture's wire listener
    "nan_joint_state": (_nan_joints, "completed", True),
    "controller_exception": (None, "error: ZeroDivisionError", False),  # the reach raises at its 800th tick
}
RAISE_AFTER = 800


def _gains_ramped_in(fake: FakeRobot, ramp_s: float = 1.0) -> tuple[float, float]:
    """(largest kp in the first 0.1 s of the stack's commands, largest kp just after the ramp): --takeover ramps the
    gains in from damping over --gain-ramp-s (1 s)."""
    got = [(t, c.motor_cmd.kp[:29].max()) for t, c, _ in fake.wire.got]
    t0 = got[0][0]
    early = max(k for t, k in got if t < t0 + 0.1)
    late = max(k for t, k in got if t0 + ramp_s + 0.05 <= t < t0 + ramp_s + 0.3)
    return early, late


@pytest.mark.parametrize("fault", list(DEPLOY_FAULTS))
def test_deploy_meets_each_fault_with_damping_on_the_wire_and_says_what_happened(fake, tmp_path, fault):
    """deploy --live against the fake robot, a fault injected while it drives the motors: the first damping
    command is on the wire within watchdog_s (0.1 s) + 20 ms of the fault, damping is what it ends on, deploy.json
    says how it ended (and, for bad joint state, that the safety layer latched damping), and the fixture checks
    every command that reached the wire."""
    import json

    inject, ended, latched = DEPLOY_FAULTS[fault]
    p = _deploy(fake.domain, tmp_path, "--takeover", raise_after=RAISE_AFTER if inject is None else None)
    undo = None
    try:
        t_end = time.monotonic() + 90
        while sum(1 for _, c, _ in fake.wire.got if c.motor_cmd.kp[:29].max() > 0) < (RAISE_AFTER - 20 if inject
                                                                                       is None else 700):
            assert time.monotonic() < t_end and p.poll() is None, p.communicate()[0][-3000:]
            time.sleep(0.002 if inject is None else 0.05)
        undo = inject(fake) if inject is not None else None
        t_fault = time.monotonic()
        if inject is None:  # the exception: at the controller's RAISE_AFTER-th tick, the last full-gain command
            while p.poll() is None and fake.wire.first_damping_after(t_fault) is None:
                time.sleep(0.001)
            t_fault = max(t for t, c, _ in fake.wire.got if c.motor_cmd.kp[:29].max() > 0)
        out = p.communicate(timeout=90)[0]
    finally:
        if undo is not None:
            undo()
        if p.poll() is None:
            p.kill()
    t_damp = fake.wire.first_damping_after(t_fault)
    assert t_damp is not None and t_damp - t_fault <= 0.1 + 0.02, (t_damp and t_damp - t_fault, out[-2000:])
    print(f"{fault}: the first damping command {1e3 * (t_damp - t_fault):.1f} ms after the fault")
    early, late = _gains_ramped_in(fake)
    assert early < 0.15 * late, (early, late)
    rep = json.loads((tmp_path / "deploy.json").read_text())
    assert rep["ended_by"].startswith(ended), rep["ended_by"]
    assert p.returncode == (0 if ended == "completed" else 1), out[-3000:]
    if inject is None:
        assert "a bug in the controller" in (tmp_path / "error.txt").read_text()  # the traceback kept
    if latched:
        assert rep["safety"]["faulted"] and rep["safety"]["counts"].get("state_invalid", 0) > 0, rep["safety"]
        after = [c for t, c, _ in fake.wire.since(t_damp)]
        assert after and all(c.motor_cmd.kp[:29].max() == 0.0 for c in after), "damping held to the end"



def test_deploy_refuses_a_robot_whose_own_controller_is_not_known_to_be_passive(fake, tmp_path):
    """No loco service and no motion switcher answer on the fake robot: without --takeover deploy sends nothing."""
    import json

    p = _deploy(fake.domain, tmp_path)
    out = p.communicate(timeout=60)[0]
    assert p.returncode == 1, out[-2000:]
    assert "nothing shows its own controller is passive" in out
    assert json.loads((tmp_path / "deploy.json").read_text())["exit_code"] == 1
    assert not fake.wire.got, "nothing was sent"


def test_run_on_a_robot_needs_confirmation_and_never_runs_without_the_safety_layer(fake, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    base = [sys.executable, "-m", "g1_stack.cli", "run", "scenarios/pregrasp_table.yaml", "--robot", "dds",
            "--domain", str(fake.domain), "--iface", "lo", "--out", str(tmp_path)]
    p = subprocess.run(base + ["--no-safety"], capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 2 and "--no-safety: refused with --robot dds" in p.stderr
    p = subprocess.run(base + ["--video"], capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 2 and "--video/--viewer: refused with --robot dds" in p.stderr
    p = subprocess.run(base, capture_output=True, text=True, env=env, timeout=90, stdin=subprocess.DEVNULL)
    assert p.returncode == 1 and not fake.wire.got, p.stdout[-2000:] + p.stderr[-2000:]


def test_another_writer_on_the_command_topic_is_a_robot_fault(fake):
    raw, safe = _stack(fake)
    stop = None
    try:
        _drive(safe, 0.1)
        stop = _publisher(fake, "rt/lowcmd", idl.LowCmd_, lambda: codec.encode_lowcmd_with_crc(_hold()), 0.01)
        with pytest.raises(RobotFault, match="another writer on rt/lowcmd"):
            _drive(safe, 3.0)
    finally:
        if stop is not None:
            stop()
        raw.stop_watchdog()


def test_doctor_fails_on_a_second_lowstate_publisher(fake):
    from g1_stack.bridge.doctor import run_checks

    stop = _publisher(fake, TOPIC_LOWSTATE, idl.LowState_, lambda: codec.encode_lowstate_with_crc(fake.state()), 0.002)
    try:
        checks, info = run_checks(fake.domain, "lo", timeout_s=2.0)
    finally:
        stop()
    assert checks.failed and info["lowstate_writers"] == 2
    assert any(r[0] == "FAIL" and "writers publish rt/lowstate" in r[2] for r in checks.rows)


def test_deploy_on_arm_sdk_ended_by_ctrl_c_damps_the_arms_then_releases_the_weight(fake, tmp_path):
    """deploy --live --arm-sdk, Ctrl-C while it drives the arms: damping goes out at once, then the blend weight
    (slot 29) fades to 0 so that the robot's own controller takes the arms back; it is 0 on the last command."""
    import json

    arm = WireListener(fake.dp, "rt/arm_sdk")
    p = _deploy(fake.domain, tmp_path, "--arm-sdk")
    try:
        t_end = time.monotonic() + 90
        while sum(1 for _, c, _ in arm.got if c.motor_cmd.q[29] > 0.5) < 50:
            assert time.monotonic() < t_end and p.poll() is None, p.communicate()[0][-3000:]
            time.sleep(0.05)
        t_sig = time.monotonic()
        p.send_signal(signal.SIGINT)
        out = p.communicate(timeout=60)[0]
    finally:
        if p.poll() is None:
            p.kill()
        time.sleep(0.1)
        arm.close()
    assert p.returncode == 130, out[-3000:]
    after = arm.since(t_sig)
    damp = [c for _, c, _ in after if c.motor_cmd.kp[:29].max() == 0.0]
    assert damp and after[0][0] - t_sig <= 0.12
    weights = [c.motor_cmd.q[29] for _, c, _ in after]
    assert weights[-1] == 0.0 and max(weights) > 0.5, weights[-10:]
    caps = SafetyLayer(_NullRobot(), SafetyConfig())
    assert arm.assert_safe(caps.kp_cap, caps.kd_cap) > 50
    assert json.loads((tmp_path / "deploy.json").read_text())["ended_by"] == "sigint"


def test_deploy_whose_robot_stops_answering_ends_cleanly_and_says_so(fake, tmp_path):
    import json

    p = _deploy(fake.domain, tmp_path, "--takeover")
    try:
        t_end = time.monotonic() + 90
        while sum(1 for _, c, _ in fake.wire.got if c.motor_cmd.kp[:29].max() > 0) < 100:
            assert time.monotonic() < t_end and p.poll() is None, p.communicate()[0][-3000:]
            time.sleep(0.05)
        fake.paused = True  # the robot goes silent
        out = p.communicate(timeout=60)[0]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 1, out[-3000:]
    rep = json.loads((tmp_path / "deploy.json").read_text())
    assert rep["ended_by"].startswith("robot_not_answering")
