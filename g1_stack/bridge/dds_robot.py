"""DDS backend of the Robot interface: the same controller code drives the in-process
simulator, the DDS sim server (``--domain 1 --iface lo``) or the real G1 (``--domain 0``).

- ``read``: the newest ``rt/lowstate`` with a valid CRC (others dropped and counted);
- ``write``: publishes ``rt/lowcmd`` (or ``rt/arm_sdk`` with ``arm_sdk=True``; the caller
  puts the blend weight in ``motor_cmd[29].q``), ``mode_machine`` copied from LowState and
  Unitree's CRC set;
- ``advance(dt)``: waits until ``dt`` of robot time has passed. Robot time is LowState's ``tick`` (ms; the
  simulator's own time on the sim server) advanced only by plausible steps: a repeated tick or one before the last
  (reordered, a reset robot) is not fresh and leaves the clock, a step over ``MAX_TICK_STEP_MS`` (a jump, a wrap)
  moves it by the host's elapsed time instead, at most that much; each is counted (``clock_faults``). Freshness is
  judged on the host's monotonic clock: no fresh tick for ``stale_after_s`` raises ``RobotNotAnswering``; more than
  ``max_clock_faults`` clock faults in a second, a second writer of ``rt/lowstate``, or another writer of the command
  topic seen writing raise ``RobotFault``;
- ``start_watchdog``: a thread of its own that sends damping at the measured angles whenever the controller's last
  write is older than its timeout (a stalled or dead controller thread, or one whose commands are all rejected);
- against the sim server, ``data`` mirrors the simulator's ground truth (``sim/truth``) in
  a local MjData for metrics only; a real robot has no truth and ``data`` is None.
"""

from __future__ import annotations

import threading
import time

import mujoco
import numpy as np
from cyclonedds.core import ReadCondition, WaitSet
from cyclonedds.internal import InvalidSample
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from models.g1.messages import LowCmd, LowState
from . import codec, idl
from .timing import LoopTimer
from .dds import (ANY_SAMPLE, ARM_SDK_WEIGHT_SLOT, TOPIC_ARM_SDK, TOPIC_LOWCMD, TOPIC_LOWSTATE, TOPIC_ODOM,
                  TOPIC_SIM_TRUTH, BytesReader, BytesWriter, participant, version_hint)


MAX_TICK_STEP_MS = 100  # the most one LowState may move the robot's clock


class RobotNotAnswering(ConnectionError):
    pass


class RobotFault(ConnectionError):
    """The robot's stream cannot be trusted (its clock, or another publisher or writer on its topics)."""


class SceneMismatch(ValueError):
    pass


def no_robot_hint(domain: int, iface: str | None) -> str:
    return (f"no rt/lowstate on DDS domain {domain}, interface {iface or 'auto'}. Check: the robot (or "
            f"`g1-stack sim-server --domain {domain} --iface {iface or 'lo'}`) is running; the domain matches "
            f"(robot 0, sim 1); the interface is the one wired to the robot; then `g1-stack doctor --domain "
            f"{domain} --iface {iface or '<nic>'}`." + version_hint())


class DdsRobot:
    def __init__(self, domain: int, iface: str | None, arm_sdk: bool = False, world=None,
                 connect_timeout_s: float = 3.0, stale_after_s: float = 0.5, dry_run: bool = False,
                 arm_weight_ramp_s: float = 1.0, max_clock_faults: int = 50, arm_engage_at_first_write: bool = True):
        self.domain, self.iface = domain, iface
        dp = participant(domain, iface)
        self._state_r = BytesReader(dp, TOPIC_LOWSTATE, idl.LowState_)
        # a dry run creates no writer at all: nothing can reach the robot
        self.dry_run = dry_run
        self.topic = TOPIC_ARM_SDK if arm_sdk else TOPIC_LOWCMD
        self._cmd_w = None if dry_run else BytesWriter(dp, self.topic, idl.LowCmd_)
        self._cmd_r = BytesReader(dp, self.topic, idl.LowCmd_, depth=64)  # sees the command topic's writers
        self.would_send: dict = {"n": 0}
        self.arm_sdk = arm_sdk
        self.arm_weight_ramp_s = arm_weight_ramp_s
        self.arm_weight = 0.0
        self._arm_t0: float | None = None
        self._arm_release_t: float | None = None
        # high-level mode: the weight stays 0 (the robot's own controller has the arms) until engage_arm_sdk()
        self._arm_engage_at_first_write = arm_engage_at_first_write
        self._dp = dp
        self._odom: object | None = None
        self._loco = None
        self._streamer = None
        self.timer = LoopTimer("control (write)", 500.0)
        self._ws = WaitSet(dp)
        self._cond = ReadCondition(self._state_r.reader, ANY_SAMPLE)
        self._ws.attach(self._cond)
        self.world = world
        self._odom_r = DataReader(dp, Topic(dp, TOPIC_ODOM, idl.SportModeState_))
        # keep-last 1: only the newest truth is used, and cyclonedds deserialises every sample taken
        self._truth_r = (DataReader(dp, Topic(dp, TOPIC_SIM_TRUTH, idl.SimTruth_), qos=Qos(Policy.History.KeepLast(1)))
                         if world is not None else None)
        self._data = mujoco.MjData(world.model) if world is not None else None
        self._truth: idl.SimTruth_ | None = None
        self._truth_dirty = False
        self.stale_after_s = stale_after_s
        self.states = 0
        self.bad_crc_states = 0
        self.malformed_states = 0
        self.cmds_sent = 0
        self.clock_faults = {"duplicate": 0, "backwards": 0, "jump": 0}
        self._recent_faults: list[float] = []  # host times of the clock faults of the last second
        self._state_writers: dict[int, float] = {}  # rt/lowstate writer handle -> host time of its last sample
        self._foreign: dict[int, int] = {}  # another writer of the command topic -> samples of it seen
        self.max_clock_faults = max_clock_faults
        self._latest: LowState | None = None
        self._last_tick: int | None = None
        self._ticks = 0  # robot time since the first state [ms], advanced by plausible tick steps only
        self._last_rx = time.monotonic()
        self._lock = threading.Lock()  # the command writer is shared with the watchdog thread
        self._last_write: float | None = None  # host time of the last write; the watchdog arms at the first
        self._wd: threading.Thread | None = None
        self._wd_stop = threading.Event()
        self.watchdog_trips = 0
        self.fault: str | None = None  # a RobotFault raised: the watchdog damps at once from then on
        self._wait_first(connect_timeout_s)

    # -- Robot interface ------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self._ticks / 1000.0

    def read(self) -> LowState:
        self._pump()
        return self._latest

    def write(self, cmd: LowCmd) -> None:
        self.timer.tick()
        if self.arm_sdk:  # Unitree's arm_sdk weight, ramped in from 0 and out to 0 (xr_teleoperate #42)
            t = self.time_s
            if self._arm_t0 is None and self._arm_engage_at_first_write:
                self._arm_t0 = t
            r = self.arm_weight_ramp_s
            w = 0.0 if self._arm_t0 is None else (1.0 if r <= 0 else min(1.0, (t - self._arm_t0) / r))
            if self._arm_release_t is not None:
                w = min(w, 0.0 if r <= 0 else max(0.0, 1.0 - (t - self._arm_release_t) / r))
            self.arm_weight = w
            cmd.motor_cmd.q[ARM_SDK_WEIGHT_SLOT] = w
        cmd.mode_machine = self._latest.mode_machine
        if self._cmd_w is None:
            cmd.crc = codec.lowcmd_crc(cmd)
            self._record_dry(cmd)
            return
        with self._lock:
            self._cmd_w.write(codec.encode_lowcmd_with_crc(cmd))
            self._last_write = time.monotonic()
            self.cmds_sent += 1

    def start_watchdog(self, timeout_s: float, damping_kd, slots) -> None:
        """From the first write on, a thread of its own damps the robot (kp 0, ``damping_kd`` at the measured
        angles, every 5 ms) while the last write is older than ``timeout_s``, and at once after a ``RobotFault``
        (the stream cannot be trusted: the exit path's own damping follows); the controller's next write takes over
        again while no fault was raised. Before the first write the robot is not ours: whatever held it (its own
        controller, the damping prelude) still does."""
        if self._cmd_w is None or self._wd is not None:
            return
        kd = np.asarray(damping_kd, np.float32)

        def loop():
            while not self._wd_stop.wait(0.005):
                with self._lock:
                    last = self._last_write
                    if last is None or self._latest is None:
                        continue  # not ours yet
                    if self.fault is None and time.monotonic() - last <= timeout_s:
                        continue  # the controller is writing
                    q = self._latest.motor_state.q[slots].astype(np.float32)
                    cmd = LowCmd.damping(np.where(np.isfinite(q), q, 0.0), kd, slots,
                                         mode_machine=self._latest.mode_machine)
                    if self.arm_sdk:
                        cmd.motor_cmd.q[ARM_SDK_WEIGHT_SLOT] = self.arm_weight
                    self._cmd_w.write(codec.encode_lowcmd_with_crc(cmd))
                    self.watchdog_trips += 1

        self._wd = threading.Thread(target=loop, name="g1-stack watchdog", daemon=True)
        self._wd.start()

    def stop_watchdog(self) -> None:
        self._wd_stop.set()
        if self._wd is not None:
            self._wd.join(timeout=1.0)

    @property
    def state_writers(self) -> dict[int, float]:
        """The writers of rt/lowstate heard from in the last second (handle -> host time of their last sample)."""
        now = time.monotonic()
        return {h: t for h, t in self._state_writers.items() if now - t < 1.0}

    def engage_arm_sdk(self) -> None:
        """Start ramping the arm_sdk weight in from 0 (high-level mode: when the reach takes the arms)."""
        if self.arm_sdk and self._arm_t0 is None:
            self._arm_t0 = self.time_s

    def odometry(self):
        """The robot's own odometry (``rt/odommodestate``, unitree_go ``SportModeState_``): the newest sample, or
        None while none has arrived."""
        for s in self._odom_r.take(64):
            if not isinstance(s, InvalidSample):
                self._odom = s
        return self._odom

    def loco(self):
        """A client of the robot's loco service (``sport``: SetVelocity, GetFsmId), made on first use."""
        if self._loco is None:
            from .loco_rpc import LocoClient
            self._loco = LocoClient(self._dp)
        return self._loco

    def velocity_streamer(self):
        """The one ``VelocityStreamer`` driving the robot's loco controller (high-level walking), started on first
        use; ``stop_walking`` ends it with velocity 0."""
        if self._streamer is None:
            from .loco_rpc import VelocityStreamer
            self._streamer = VelocityStreamer(self.loco())
        return self._streamer

    @property
    def walking(self) -> bool:
        return self._streamer is not None and not self._streamer.stopped

    def stop_walking(self) -> None:
        if self._streamer is not None:
            self._streamer.stop()

    def release_arm_sdk(self) -> None:
        """Start fading the arm_sdk weight to 0 (the robot's controller takes the arms back)."""
        self._arm_release_t = self.time_s

    def _record_dry(self, cmd: LowCmd) -> None:
        m, w = cmd.motor_cmd, self.would_send
        en = m.mode[:29] == 1
        w["n"] += 1
        w["enabled_motors"] = int(en.sum())
        for f in ("kp", "kd", "tau", "q"):
            v = np.abs(getattr(m, f)[:29])
            w[f"max_abs_{f}"] = round(max(w.get(f"max_abs_{f}", 0.0), float(v.max())), 3)
        if w["n"] == 1:
            w["first"] = {f: [round(float(x), 3) for x in getattr(m, f)[:29]] for f in ("q", "kp", "kd", "tau")}

    def advance(self, dt_s: float) -> None:
        target = self.time_s + dt_s - 1e-6
        while True:
            self._pump()
            self._check()
            if self.time_s >= target:
                return
            self._ws.wait(duration(milliseconds=20))

    def _check(self) -> None:
        now = time.monotonic()
        if now - self._last_rx > self.stale_after_s:
            raise RobotNotAnswering(f"rt/lowstate stopped (no fresh tick) for {self.stale_after_s} s; " +
                                    no_robot_hint(self.domain, self.iface))
        self._recent_faults = [t for t in self._recent_faults if now - t < 1.0]
        if len(self._recent_faults) > self.max_clock_faults:
            raise self._fault(f"rt/lowstate's clock is not trustworthy: {len(self._recent_faults)} duplicate, "
                              f"reordered or jumping ticks in 1 s (all so far: {self.clock_faults}); another "
                              f"publisher, a frozen or a reset robot")
        self._state_writers = {h: t for h, t in self._state_writers.items() if now - t < 1.0}
        if len(self._state_writers) > 1:
            raise self._fault(f"{len(self._state_writers)} writers publish rt/lowstate: only the robot may (another "
                              f"sim server or robot on domain {self.domain}?)")
        ours = self._cmd_w.handle if self._cmd_w is not None else None
        for _, h in self._cmd_r.take_with_writers(64):
            if h != ours:
                self._foreign[h] = self._foreign.get(h, 0) + 1
        active = [h for h, n in self._foreign.items() if n >= 2]  # two samples: a writer at work, not a stray one
        if active and ours is not None:
            raise self._fault(f"another writer on {self.topic} ({len(active)}): two controllers must never drive the "
                              f"motors")

    def _fault(self, why: str) -> RobotFault:
        self.fault = why
        return RobotFault(why)

    def start_xy_yaw(self, default: tuple[float, float, float], wait_s: float = 0.5) -> tuple[float, float, float]:
        """Where the robot is, from its own odometry (``rt/odommodestate``), to start the
        stack's estimator from; ``default`` (the operator's placement) when it publishes none."""
        t_end = time.monotonic() + wait_s
        odom = None
        while odom is None and time.monotonic() < t_end:
            got = [s for s in self._odom_r.take(64) if not isinstance(s, InvalidSample)]
            odom = got[-1] if got else None
            if odom is None:
                time.sleep(0.02)
        if odom is None:
            return default
        return float(odom.position[0]), float(odom.position[1]), float(odom.imu_state.rpy[2])

    # -- ground truth (sim server only) -----------------------------------------------------

    @property
    def data(self) -> mujoco.MjData | None:
        if self._truth_r is None:
            return None
        for s in self._truth_r.take(4):
            if not isinstance(s, InvalidSample):
                self._truth, self._truth_dirty = s, True
        if self._truth is None:
            return None  # no sim/truth on this domain: a real robot
        if self._truth_dirty and self._truth is not None:
            d = self._data
            if len(self._truth.qpos) != self.world.model.nq:
                raise SceneMismatch(f"the sim server's scene has nq={len(self._truth.qpos)}, this scenario's "
                                    f"{self.world.model.nq}: start it with the same scenario and seed "
                                    f"(`g1-stack sim-server --scenario SCENARIO --seed N`)")
            d.qpos[:] = self._truth.qpos
            d.qvel[:] = self._truth.qvel
            d.time = self._truth.time_s
            mujoco.mj_fwdPosition(self.world.model, d)  # poses and contacts: what the metrics read
            self._truth_dirty = False
        return self._data

    @property
    def rejected_cmds(self) -> int:
        return int(self._truth.cmds_rejected + self._truth.cmds_dropped) if self._truth else 0

    @property
    def clamp_steps(self) -> int:
        return int(self._truth.torque_clamp_steps) if self._truth else 0

    # -- internals ---------------------------------------------------------------------------

    def _wait_first(self, timeout_s: float) -> None:
        t_end = time.monotonic() + timeout_s
        while self._latest is None:
            if time.monotonic() > t_end:
                raise RobotNotAnswering(no_robot_hint(self.domain, self.iface))
            self._ws.wait(duration(milliseconds=50))
            self._pump()
        self._last_rx = time.monotonic()

    def _pump(self) -> None:
        for data, writer in self._state_r.take_with_writers():
            self._state_writers[writer] = time.monotonic()
            try:
                st, crc_ok = codec.decode_lowstate_checked(data)
            except codec.WireError:
                self.malformed_states += 1
                continue
            if not crc_ok:
                self.bad_crc_states += 1
                continue
            self.states += 1
            if self._last_tick is not None:
                step = (st.tick - self._last_tick) & 0xFFFFFFFF
                kind = "duplicate" if step == 0 else ("backwards" if step >= 0x80000000 else
                                                      ("jump" if step > MAX_TICK_STEP_MS else None))
                if kind is not None:
                    self.clock_faults[kind] += 1
                    if kind != "duplicate":  # a frozen clock is a dead robot: RobotNotAnswering, not a fault count
                        self._recent_faults.append(time.monotonic())
                    if kind != "jump":  # a repeated or older tick is not fresh (frozen: RobotNotAnswering)
                        continue
                    step = min(int((time.monotonic() - self._last_rx) * 1000), MAX_TICK_STEP_MS)
                self._ticks += step
            self._last_rx = time.monotonic()
            self._last_tick = st.tick
            self._latest = st
