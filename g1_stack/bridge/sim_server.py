"""The DDS sim server: the MuJoCo G1 answering over DDS exactly like the robot.

- ``rt/lowstate`` at 500 Hz of wall-clock time, with Unitree's CRC;
- ``rt/lowcmd`` obeyed only with a valid CRC and the robot's ``mode_machine``; anything else
  is dropped and counted (``cmds_dropped``), never applied;
- ``rt/arm_sdk``: the CRC checked (not ``mode_machine``: Unitree's arm_sdk examples leave it
  0); ``motor_cmd[29].q`` (clipped to [0, 1]) blends its waist and arm commands (motors
  12..28 that it drives, kp or kd > 0) over the internal controller's; a stream that stops
  for ``watchdog_s`` fades out over ``arm_fade_s``;
- a firmware-like watchdog: a ``rt/lowcmd`` stream that stops for ``watchdog_s`` leaves the
  motors in damping (kp 0, kd ``damping_kd``) until commands come back or the FSM changes;
- the loco RPC service ``sport`` (GetFsmId, SetFsmId, SetVelocity) backed by the project's
  own controllers: FSM 4 stands with the standing balance controller, FSM 500 runs the
  walking controller (control/locomotion), which SetVelocity drives;
- ``rt/odommodestate`` (unitree_go SportModeState_) from the internal leg odometry, and
  ``sim/truth`` (simulator ground truth for metrics, never read by controllers).

Physics steps at 2 ms; the loop is paced to the wall clock and reports its rate and jitter.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from control.kinematics import base_velocity_world, base_yaw, build_pin_model
from control.reach import ReachController
from models.g1 import constants as C

from models.g1.messages import LowCmd, LowState
from ..robot.mujoco_backend import MujocoRobot
from ..sim.world import World
from . import codec, idl
from .dds import (ARM_SDK_WEIGHT_SLOT, TOPIC_ARM_SDK, TOPIC_LOWCMD, TOPIC_LOWSTATE, TOPIC_ODOM, TOPIC_SIM_TRUTH,
                  BytesReader, BytesWriter, participant)
from .loco_rpc import (ERR_NOT_IMPL, ERR_PARAMETER, FSM_DAMP, FSM_START, FSM_STAND_UP, FSM_ZERO_TORQUE,
                       GET_FSM_ID, GET_FSM_MODE, LOCO_API_VERSION, LOCO_SERVICE, MOTION_SWITCHER_API_VERSION,
                       MOTION_SWITCHER_SERVICE, MS_CHECK_MODE, MS_RELEASE_MODE, MS_SELECT_MODE, OK, SET_FSM_ID,
                       SET_VELOCITY, RpcServer)
from .timing import LoopTimer, Pacer, realtime_priority

MOTORS = np.arange(C.NUM_MOTORS)
ARM_SLOTS = np.arange(12, 29)  # waist + arms: what rt/arm_sdk drives
# simulator-only RPC: put the robot back at its start pose; lose every incoming command for a while (a one-way
# network partition: state still goes out)
SIM_SERVICE, SIM_RESET, SIM_PARTITION = "sim", 1001, 1002


@dataclass
class ServerConfig:
    rate_hz: float = 500.0
    watchdog_s: float = 0.1
    damping_kd: float = 3.0
    arm_fade_s: float = 0.5
    odom_hz: float = 500.0  # as the robot's rt/odommodestate
    truth_hz: float = 500.0
    start_fsm: int = FSM_START  # balance, ready to walk: SetVelocity works at once, as on a started G1
    log_every_s: float = 5.0
    rt_priority: int = 0  # the physics loop under SCHED_FIFO at this priority (0: the normal scheduler)


@dataclass
class Counters:
    lowcmd_ok: int = 0
    arm_sdk_ok: int = 0
    bad_crc: int = 0
    wrong_mode_machine: int = 0
    partitioned: int = 0  # commands lost to a simulated partition (SIM_PARTITION)
    malformed: int = 0
    watchdog_trips: int = 0
    rpc_errors: int = 0

    @property
    def dropped(self) -> int:
        return self.bad_crc + self.wrong_mode_machine + self.malformed


class LocoService:
    """The ``sport`` service's state machine, run by the sim server's own controllers.

    FSM 0 zero torque, 1 damp, 4 stand up, 500 start (balance, ready to walk). SetVelocity
    is accepted in FSM 500 and held for its ``duration``; it needs ``walker`` (an object with
    ``reset(state, xy_yaw)``, ``set_velocity(vx, vy, wz)``, ``step(state, t) -> LowCmd``) and
    answers 3203 (not implemented) without one.
    """

    def __init__(self, stand: ReachController, start_xy_yaw, start_fsm: int, walker=None):
        self.stand = stand
        self.walker = walker
        self.fsm = start_fsm
        self.xy_yaw = start_xy_yaw
        self.velocity = (0.0, 0.0, 0.0)
        self.velocity_until = 0.0
        self._needs_reset = True

    def handle(self, api_id: int, p: dict, now_s: float) -> tuple[int, object]:
        if api_id == GET_FSM_ID:
            return OK, {"data": self.fsm}
        if api_id == GET_FSM_MODE:
            return OK, {"data": 0 if self.fsm == FSM_START and not any(self.velocity) else 1}
        if api_id == SET_FSM_ID:
            fsm = p.get("data")
            if fsm not in (FSM_ZERO_TORQUE, FSM_DAMP, FSM_STAND_UP, FSM_START):
                return ERR_PARAMETER, {"error": f"fsm id {fsm!r}: the sim supports 0 (zero torque), 1 (damp), "
                                                f"4 (stand up), 500 (start)"}
            if fsm != self.fsm:
                self.fsm = int(fsm)
                self._needs_reset = True
            return OK, {}
        if api_id == SET_VELOCITY:
            v = p.get("velocity")
            d = float(p.get("duration", 1.0))
            if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v)) \
                    or not np.all(np.isfinite(v)) or not np.isfinite(d) or d < 0:
                return ERR_PARAMETER, {"error": "expected {\"velocity\": [vx, vy, wz], \"duration\": s>=0}, finite"}
            if self.fsm != FSM_START:
                return ERR_PARAMETER, {"error": f"SetVelocity needs FSM 500 (start); FSM is {self.fsm}"}
            if self.walker is None:
                return ERR_NOT_IMPL, {"error": "this build has no walking controller; SetVelocity is not available"}
            self.velocity = tuple(float(x) for x in v)
            self.velocity_until = now_s + d
            return OK, {}
        return ERR_NOT_IMPL, {"error": f"api {api_id} not implemented by the sim"}

    def command(self, state: LowState, t_s: float, damping_kd: float) -> LowCmd:
        if self.fsm in (FSM_ZERO_TORQUE, FSM_DAMP):
            self._needs_reset = True
            return damping_cmd(state, 0.0 if self.fsm == FSM_ZERO_TORQUE else damping_kd,
                               enabled=self.fsm == FSM_DAMP)
        if self._needs_reset:
            est = self.walker.estimate if self.walker is not None and self.fsm == FSM_START else None
            est = est if est is not None else self.stand.estimate
            if est is not None:
                self.xy_yaw = (float(est.q[0]), float(est.q[1]), base_yaw(est.q))
            self.stand.reset(state, self.xy_yaw)
            if self.walker is not None:
                self.walker.reset(state, self.xy_yaw)
            self._needs_reset = False
        if self.walker is not None and self.fsm == FSM_START:
            v = self.velocity if t_s < self.velocity_until else (0.0, 0.0, 0.0)
            self.walker.set_velocity(*v)
            return self.walker.step(state, t_s)
        return self.stand.step(state, t_s)


class WalkerService:
    """The walking controller behind ``SetVelocity``: commands pass the same limiter (velocity,
    acceleration and jerk limits, ruckig) as in the stack's own walking tasks."""

    def __init__(self, table, dt_s: float, cfg=None, limits=None):
        from control.locomotion.commands import CommandLimiter
        from control.locomotion.walking import WalkingController

        self.ctrl = WalkingController(build_pin_model(), table, dt_s, cfg)
        self.limiter = CommandLimiter(dt_s, limits)
        self.want = np.zeros(3)

    def reset(self, state: LowState, xy_yaw) -> None:
        self.ctrl.reset(state, xy_yaw)
        self.limiter.reset()
        self.want = np.zeros(3)

    def set_velocity(self, vx: float, vy: float, wz: float) -> None:
        self.want = np.array([vx, vy, wz], dtype=float)

    def step(self, state: LowState, t_s: float) -> LowCmd:
        self.ctrl.set_command(*self.limiter.update(self.want))
        return self.ctrl.step(state, t_s)

    @property
    def estimate(self):
        return self.ctrl.estimate


def damping_cmd(state: LowState, kd: float, enabled: bool = True) -> LowCmd:
    """Damping of all 29 motors at their measured angles (the robot's FSM 1, or 0 disabled)."""
    return LowCmd.damping(state.motor_state.q[MOTORS], kd, MOTORS, enabled, state.mode_machine)


def blend_arm_sdk(base: LowCmd, arm: LowCmd, w: float) -> LowCmd:
    """Unitree's arm_sdk: ``w`` of the SDK's waist/arm command over the base command, on the
    waist/arm motors the SDK command drives (kp or kd > 0); the others stay the base's (many
    arm_sdk clients fill only the arm joints and leave the waist slots zero)."""
    out = base.copy()
    s = ARM_SLOTS[(arm.motor_cmd.kp[ARM_SLOTS] > 0) | (arm.motor_cmd.kd[ARM_SLOTS] > 0)]
    for f in ("q", "dq", "tau", "kp", "kd"):
        b, a = getattr(base.motor_cmd, f)[s], getattr(arm.motor_cmd, f)[s]
        getattr(out.motor_cmd, f)[s] = (1 - w) * b + w * a
    return out


class SimServer:
    def __init__(self, world: World, domain: int, iface: str | None, start_xy_yaw, config: ServerConfig | None = None,
                 walker: bool = True, walking=None):
        self.cfg = config or ServerConfig()
        self.world = world
        walker = WalkerService(world.joints, 1.0 / self.cfg.rate_hz, walking) if walker else None
        self.robot = MujocoRobot(world)
        dp = participant(domain, iface)
        self.dp = dp
        self._state_w = BytesWriter(dp, TOPIC_LOWSTATE, idl.LowState_)
        self._cmd_r = BytesReader(dp, TOPIC_LOWCMD, idl.LowCmd_)
        self._arm_r = BytesReader(dp, TOPIC_ARM_SDK, idl.LowCmd_)
        self._truth_w = BytesWriter(dp, TOPIC_SIM_TRUTH, idl.SimTruth_)
        self._odom_w = BytesWriter(dp, TOPIC_ODOM, idl.SportModeState_)
        self._odom_enc = codec.OdometryEncoder()
        stand = ReachController(build_pin_model(), world.joints, world.model, [], 1.0 / self.cfg.rate_hz)
        self.loco = LocoService(stand, start_xy_yaw, self.cfg.start_fsm, walker)
        self.rpc = RpcServer(dp, LOCO_SERVICE, lambda a, p: self.loco.handle(a, p, self.robot.time_s),
                             LOCO_API_VERSION)
        self.ms_rpc = RpcServer(dp, MOTION_SWITCHER_SERVICE, self._motion_switcher, MOTION_SWITCHER_API_VERSION)
        # simulator-only service (no such thing on a robot): reset the episode without a restart
        self.sim_rpc = RpcServer(dp, SIM_SERVICE, self._sim_handle, "sim-1")
        self._start_xy_yaw = start_xy_yaw
        self.n = Counters()
        self.timer = LoopTimer("sim-server", self.cfg.rate_hz)
        self._pacer = Pacer(self.cfg.rate_hz)
        self.scheduler = "normal"
        self._lowcmd: LowCmd | None = None
        self._lowcmd_t = -1e9
        self._arm: LowCmd | None = None
        self._arm_t = -1e9
        self._damped_by_watchdog = False
        self._drop_until = -1.0
        self._state = self.robot.read()
        stand.reset(self._state, start_xy_yaw)  # anchor the odometry at the start pose

    def _motion_switcher(self, api_id: int, p: dict) -> tuple[int, object]:
        """Unitree's motion switcher, truthfully: mode "ai" while the robot's own controller (FSM 4 or 500) owns the
        motors, "" once released or taken over by a low-level client; ReleaseMode damps (FSM 1)."""
        if api_id == MS_CHECK_MODE:
            own = self.loco.fsm in (FSM_STAND_UP, FSM_START) and self._lowcmd is None
            return OK, {"form": "0", "name": "ai" if own else ""}
        if api_id == MS_RELEASE_MODE:
            self.loco.fsm = FSM_DAMP
            return OK, {}
        if api_id == MS_SELECT_MODE:
            if p.get("name") not in ("ai", "normal"):
                return ERR_PARAMETER, {"error": f"mode {p.get('name')!r}: the sim has 'ai' (its walker)"}
            self._lowcmd, self.loco.fsm = None, FSM_START
            return OK, {}
        return ERR_NOT_IMPL, {"error": f"motion switcher: api {api_id} unknown"}

    def _sim_handle(self, api_id: int, p: dict) -> tuple[int, object]:
        if api_id == SIM_PARTITION:
            drop_s = p.get("drop_s")
            if not isinstance(drop_s, (int, float)) or not 0 <= drop_s <= 60:
                return ERR_PARAMETER, {"error": f"drop_s {drop_s!r}: seconds of lost commands, in [0, 60]"}
            self._drop_until = self.robot.time_s + float(drop_s)
            return OK, {"time_s": self.robot.time_s}
        if api_id != SIM_RESET:
            return ERR_NOT_IMPL, {"error": f"sim service: api {api_id} unknown; {SIM_RESET} = reset, "
                                         f"{SIM_PARTITION} = partition"}
        tick = self.robot.tick
        self.robot.reset()
        self.robot.tick = tick  # the robot's clock never jumps back
        self._state = self.robot.read()
        self._lowcmd, self._arm, self._damped_by_watchdog = None, None, False
        self._drop_until = -1.0
        fsm = p.get("fsm", self.cfg.start_fsm)
        if fsm not in (FSM_ZERO_TORQUE, FSM_DAMP, FSM_STAND_UP, FSM_START):
            return ERR_PARAMETER, {"error": f"fsm {fsm!r}: allowed 0, 1, 4, 500"}
        self.loco.fsm = int(fsm)
        self.loco.xy_yaw = self._start_xy_yaw
        self.loco.stand.reset(self._state, self._start_xy_yaw)
        if self.loco.walker is not None:
            self.loco.walker.reset(self._state, self._start_xy_yaw)
        self.loco._needs_reset = False  # both controllers start from the start pose, not an old estimate
        return OK, {"time_s": self.robot.time_s}

    # -- incoming commands ----------------------------------------------------------------

    def _valid(self, data: bytes, check_mode_machine: bool = True) -> LowCmd | None:
        try:
            cmd, crc_ok = codec.decode_lowcmd_checked(data)
        except codec.WireError:
            self.n.malformed += 1
            return None
        if not crc_ok:
            self.n.bad_crc += 1
            return None
        if check_mode_machine and cmd.mode_machine != self.robot.mode_machine:
            self.n.wrong_mode_machine += 1
            return None
        return cmd

    def _receive(self, t: float) -> None:
        if t < self._drop_until:  # partitioned: commands are lost on the way in
            self.n.partitioned += len(self._cmd_r.take()) + len(self._arm_r.take())
            return
        for data in self._cmd_r.take():
            cmd = self._valid(data)
            if cmd is not None:
                self._lowcmd, self._lowcmd_t = cmd, t
                self.n.lowcmd_ok += 1
                self._damped_by_watchdog = False
                if self.loco.fsm in (FSM_STAND_UP, FSM_START):  # a low-level client took the motors: the robot's
                    self.loco.fsm = FSM_DAMP  # own controller has let go, and damping is what follows the client
        for data in self._arm_r.take():
            # Unitree's arm_sdk examples leave mode_machine at 0: only the CRC is checked here
            cmd = self._valid(data, check_mode_machine=False)
            if cmd is not None:
                self._arm, self._arm_t = cmd, t
                self.n.arm_sdk_ok += 1

    def _command(self, t: float) -> LowCmd:
        st = self._state
        if self._lowcmd is not None:  # a low-level client owns the motors; the odometry keeps running
            self.loco.stand.estimate = self.loco.stand.odometry.update(st)
            if t - self._lowcmd_t <= self.cfg.watchdog_s:
                return self._lowcmd
            if not self._damped_by_watchdog:
                self.n.watchdog_trips += 1
                self._damped_by_watchdog = True
                print(f"[sim-server] t={t:.3f}s: no valid rt/lowcmd for {t - self._lowcmd_t:.3f} s "
                      f"(watchdog {self.cfg.watchdog_s} s): damping", flush=True)
            return damping_cmd(st, self.cfg.damping_kd)
        base = self.loco.command(st, t, self.cfg.damping_kd)
        if self._arm is not None:
            w = float(np.clip(np.nan_to_num(self._arm.motor_cmd.q[ARM_SDK_WEIGHT_SLOT]), 0.0, 1.0))
            stale = t - self._arm_t - self.cfg.watchdog_s
            if stale > 0:
                w *= max(0.0, 1.0 - stale / self.cfg.arm_fade_s)
            if w > 0:
                return blend_arm_sdk(base, self._arm, w)
        return base

    # -- outgoing state -------------------------------------------------------------------

    def _publish(self, k: int) -> None:
        st = self._state
        self._state_w.write(codec.encode_lowstate_with_crc(st))
        self.timer.tick()  # the loop's period: that of rt/lowstate
        d = self.robot.data
        if k % max(1, int(round(self.cfg.rate_hz / self.cfg.truth_hz))) == 0:
            self._truth_w.write(codec.encode_sim_truth(float(d.time), d.qpos, d.qvel, (
                self.n.lowcmd_ok + self.n.arm_sdk_ok, self.n.dropped, self.robot.rejected_cmds, self.n.watchdog_trips,
                self.robot.clamp_steps)))
        if k % max(1, int(round(self.cfg.rate_hz / self.cfg.odom_hz))) == 0:
            self._odom_w.write(self._odometry(st, d.time))

    def _odometry(self, st: LowState, t: float) -> bytes:
        """The internal controller's leg odometry, as the robot's odometry service reports it (CDR)."""
        walking = self.loco.walker is not None and self.loco.fsm == FSM_START and self._lowcmd is None
        est = self.loco.walker.estimate if walking else self.loco.stand.estimate
        if est is None:
            return self._odom_enc.encode(t, np.zeros(3), np.zeros(3), 0.0, st.imu_state, mode=0)
        return self._odom_enc.encode(t, est.q[0:3], base_velocity_world(est.q, est.v), float(st.imu_state.gyroscope[2]),
                                     st.imu_state, mode=int(self.loco.fsm != FSM_DAMP))

    def _serve_rpc(self) -> None:
        """RPC never stops the physics: a request that breaks the handler is counted and logged."""
        for srv in (self.rpc, self.ms_rpc, self.sim_rpc):
            try:
                srv.poll()
            except Exception as e:  # noqa: BLE001 - the loop must go on; the error is reported
                self.n.rpc_errors += 1
                if self.n.rpc_errors <= 5:
                    print(f"[sim-server] RPC error ({type(e).__name__}: {e}); physics continues", flush=True)

    # -- loop ------------------------------------------------------------------------------

    def stats(self) -> dict:
        return {"sim_time_s": round(self.robot.time_s, 3), "fsm": self.loco.fsm,
                "base_height_m": round(float(self.robot.data.qpos[2]), 4),
                "base_xy_m": [round(float(x), 3) for x in self.robot.data.qpos[0:2]],
                "counters": {**self.n.__dict__, "dropped": self.n.dropped,
                             "rejected_by_drivers": self.robot.rejected_cmds},
                "lowstate_sent": self._state_w.sent, "rpc_handled": self.rpc.handled,
                "loop": self.timer.summary(), "late_restarts": self._pacer.late, "scheduler": self.scheduler,
                "command_limiter": None if self.loco.walker is None else self.loco.walker.limiter.counters()}

    def run(self, duration_s: float | None = None, stats_path: Path | None = None, quiet: bool = False) -> dict:
        self.scheduler = realtime_priority(self.cfg.rt_priority)  # this thread only: DDS's own threads stay normal
        self._pacer = Pacer(self.cfg.rate_hz)
        k = 0
        next_log = time.perf_counter() + self.cfg.log_every_s
        wall0 = time.perf_counter()
        try:
            while duration_s is None or time.perf_counter() - wall0 < duration_s:
                # the state goes out first, on the loop's clock as the robot's own state publisher does, whatever the
                # period's work costs; a command that arrives during a period drives the next one
                self._publish(k)
                t = self.robot.time_s
                self._receive(t)
                self._serve_rpc()
                cmd = self._command(t)
                self.robot.write(cmd)
                self.robot.step()
                self._state = self.robot.read()
                k += 1
                if not quiet and time.perf_counter() > next_log:
                    next_log += self.cfg.log_every_s
                    s = self.timer.summary()
                    warn = self.timer.warning()
                    print(f"[sim-server] t={self.robot.time_s:.1f}s {s['rate_hz']:.0f} Hz (p99 {s['period_ms_p99']} ms) "
                          f"fsm={self.loco.fsm} lowcmd={self.n.lowcmd_ok} arm_sdk={self.n.arm_sdk_ok} "
                          f"dropped={self.n.dropped} (crc {self.n.bad_crc}) watchdog={self.n.watchdog_trips}"
                          + (f"  WARNING {warn}" if warn else ""), flush=True)
                self._pacer.wait()
        except KeyboardInterrupt:
            pass
        out = self.stats()
        if stats_path is not None:
            stats_path.parent.mkdir(parents=True, exist_ok=True)
            stats_path.write_text(json.dumps(out, indent=2))
        return out
