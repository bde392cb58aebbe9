"""Safety layer between the stack and any robot (in-process sim, DDS sim server, real G1).

Every LowCmd the stack writes passes through ``SafetyLayer.write``; what reaches the robot is:

- rejected whole (the last safe command is held) when an enabled motor's q, dq, tau, kp or
  kd is NaN/Inf or a gain is negative; a rejected command does not count as a command for the watchdog;
- joint targets clipped into the joint limits, target velocity to the velocity limits,
  feed-forward torque to the torque limits, gains to each joint's cap (the joint's torque limit at
  ``kp_full_torque_error_rad`` of error / ``kd_full_torque_speed_rad_s`` of speed, at most ``max_kp`` /
  ``max_kd``); disabled motors and the slots beyond the G1's 29 go out as zeros;
- joint targets rate-limited: each moves at most ``max_target_rate_rad_s`` from the last
  target sent (from the measured angle at start);
- gains ramped from damping (kp 0, kd ``damping_kd``) to the commanded ones over
  ``gain_ramp_s`` at start and after every damping episode, so motors never snap back at
  full gain (lerobot #3684); the feed-forward torque is not ramped (it carries gravity);
- replaced by damping (kp 0, kd ``damping_kd``, tau 0) when the stack's commands go stale
  (no write for ``watchdog_s`` of robot time: checked in ``advance``), on e-stop (latched
  until ``clear_estop``), and on a fall (IMU tilt over ``fall_tilt_rad``, latched).

The state is checked before the controller sees it: a non-finite or out-of-range joint angle or velocity, a motor
hotter than ``max_motor_temperature_c``, or one reporting error bits (``motor_error_mask``), is replaced by its last
valid value (counted, ``state_invalid``), that motor is held in damping while it stays bad, and
``max_bad_states`` invalid states in a row latch damping (``state_fault``). What leaves the layer is checked last:
every field finite, every gain within its cap (``output_check``; a failing command is replaced by damping).

Each intervention is counted by kind in ``counts`` and logged (first ``max_log`` events).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from models.config import Annotated, NonNegative, Positive, Range
from models.g1 import constants as C

from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState

NM = C.NUM_MOTORS
KINDS = ("rejected_nonfinite", "rejected_negative_gain", "q_clipped", "dq_clipped", "tau_clipped", "gain_clipped",
         "rate_limited", "watchdog_damping", "estop_damping", "fall_damping", "gain_ramp", "state_invalid",
         "state_fault", "output_check")


@dataclass
class SafetyConfig:
    max_target_rate_rad_s: Positive = 12.0  # joint target slew limit (walking swings hips at ~7 rad/s)
    q_margin_rad: NonNegative = 0.01  # targets kept this far inside the joint limits
    max_kp: NonNegative = 500.0
    max_kd: NonNegative = 50.0
    damping_kd: NonNegative = 3.0  # Unitree's damping mode: kp 0, a moderate kd
    watchdog_s: Positive = 0.1  # no command for this long -> damping
    gain_ramp_s: NonNegative = 1.0
    fall_tilt_rad: Annotated[float, Range(0.0, 3.2, lo_open=True)] = 0.9  # pelvis tilt that counts as a fall
    max_log: Annotated[int, Range(lo=0)] = 50
    kp_full_torque_error_rad: Positive = 0.1  # per-joint kp cap: the joint's torque limit at this position error
    kd_full_torque_speed_rad_s: Positive = 1.0  # per-joint kd cap: the torque limit at this velocity error
    q_state_margin_rad: NonNegative = 0.2  # a measured angle this far outside the joint's range is invalid
    max_bad_states: Annotated[int, Range(lo=1)] = 25  # invalid states in a row (50 ms at 500 Hz) latch damping
    max_motor_temperature_c: Positive = 100.0  # a motor reporting more (either sensor) is held in damping
    # MotorState_.motorstate bits that mark a motor fault (any set bit by default: Unitree does not publish their
    # meanings); a motor reporting one is held in damping. Narrow it if a firmware sets status bits in normal running
    motor_error_mask: Annotated[int, Range(0, 0xFFFFFFFF)] = 0xFFFFFFFF


_FIELDS = ("q", "dq", "tau", "kp", "kd")


@dataclass
class Intervention:
    t_s: float
    kind: str
    detail: str

    def as_dict(self) -> dict:
        return {"t_s": round(self.t_s, 4), "kind": self.kind, "detail": self.detail}


def _tilt_rad(quat_wxyz: np.ndarray) -> float:
    w, x, y, z = quat_wxyz.tolist()
    n = w * w + x * x + y * y + z * z
    if not math.isfinite(n) or n < 1e-9:
        return float("nan")
    zz = 1.0 - 2.0 * (x * x + y * y) / n  # body z axis . world z
    return math.acos(min(1.0, max(-1.0, zz)))


class SafetyLayer:
    """A ``Robot`` that wraps another and makes every command it forwards safe."""

    def __init__(self, robot, config: SafetyConfig | None = None, motor_slots: np.ndarray | None = None):
        self.robot = robot
        self.cfg = config or SafetyConfig()
        self.slots = np.arange(NM) if motor_slots is None else np.asarray(motor_slots)
        sl = self.slots
        contiguous = len(sl) and np.array_equal(sl, np.arange(sl[0], sl[0] + len(sl)))
        self._ix = slice(int(sl[0]), int(sl[0]) + len(sl)) if contiguous else sl  # views on the 500 Hz path
        j = C.JOINTS
        m = self.cfg.q_margin_rad
        self.q_lo = np.array([j[i].q_min_rad + m for i in range(NM)], dtype=np.float32)
        self.q_hi = np.array([j[i].q_max_rad - m for i in range(NM)], dtype=np.float32)
        self.dq_max = np.array([j[i].dq_max_rad_s for i in range(NM)], dtype=np.float32)
        self.tau_max = np.array([j[i].tau_max_nm for i in range(NM)], dtype=np.float32)
        cfg = self.cfg
        self.kp_cap = np.minimum(self.tau_max / cfg.kp_full_torque_error_rad, cfg.max_kp).astype(np.float32)
        self.kd_cap = np.minimum(self.tau_max / cfg.kd_full_torque_speed_rad_s, cfg.max_kd).astype(np.float32)
        self.kd_damp = np.minimum(cfg.damping_kd, self.kd_cap)  # Unitree's damping kd, within each joint's cap
        self.q_state_lo = np.array([j[i].q_min_rad for i in range(NM)]) - cfg.q_state_margin_rad
        self.q_state_hi = np.array([j[i].q_max_rad for i in range(NM)]) + cfg.q_state_margin_rad
        self.dq_state_max = 3.0 * self.dq_max  # a measured speed beyond this is a sensor fault, not motion
        self._rest = np.setdiff1d(np.arange(C.NUM_MOTOR_SLOTS), self.slots)  # slots that must go out empty
        if len(self._rest) and np.array_equal(self._rest, np.arange(self._rest[0], C.NUM_MOTOR_SLOTS)):
            self._rest = slice(int(self._rest[0]), C.NUM_MOTOR_SLOTS)
        self._temp_max = np.int16(min(cfg.max_motor_temperature_c, np.iinfo(np.int16).max))
        self._error_mask = np.uint32(cfg.motor_error_mask)
        self.counts = dict.fromkeys(KINDS, 0)
        self.log: list[Intervention] = []
        self.estopped = False
        self.fallen = False
        self._last_q: np.ndarray | None = None  # last target sent [motor order]
        self._last_cmd_t: float | None = None  # robot time of the stack's last write
        self._last_sent_t: float | None = None
        self._ramp_t0: float | None = None
        self._damping = False
        self._last_safe: LowCmd | None = None
        self._state: LowState | None = None
        self.faulted = False  # max_bad_states invalid states in a row: damping latched
        self._valid_q: np.ndarray | None = None  # last valid measured angle and velocity per motor
        self._valid_dq: np.ndarray | None = None
        self._bad = np.zeros(NM, dtype=bool)  # motors whose state is invalid now: held in damping
        self._bad_run = 0
        start = getattr(robot, "start_watchdog", None)
        if callable(start):  # a backend with a writer thread of its own damps a stalled controller by itself
            start(self.cfg.watchdog_s, self.kd_damp, self.slots)

    def __getattr__(self, name):  # everything else (data, rejected_cmds, ...) is the wrapped robot's
        if name == "robot":
            raise AttributeError(name)
        return getattr(self.robot, name)

    # -- Robot interface --------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self.robot.time_s

    def read(self) -> LowState:
        st = self._checked(self.robot.read())
        self._state = st
        tilt = _tilt_rad(st.imu_state.quaternion)
        if not self.fallen and (not np.isfinite(tilt) or tilt > self.cfg.fall_tilt_rad):
            self.fallen = True
            self._note("fall_damping", f"pelvis tilt {tilt:.2f} rad > {self.cfg.fall_tilt_rad} rad: damping, latched")
        return st

    def write(self, cmd: LowCmd) -> None:
        t = self.time_s
        if self._last_cmd_t is None:
            self._last_cmd_t = t  # the watchdog runs from the first write, valid or not
        if self.estopped or self.fallen or self.faulted:
            self._last_cmd_t = t
            kind = "estop_damping" if self.estopped else ("fall_damping" if self.fallen else "state_fault")
            self._send_damping(kind, count=False)
            return
        recovering = self._damping
        if recovering:  # back from damping: the gains ramp in again
            self._ramp_t0 = t
        safe = self._sanitize(cmd, t)
        if safe is None:
            if self._last_q is None or recovering:
                self._send_damping("rejected_nonfinite", count=False)
            return  # else the robot holds the last safe command, and the watchdog keeps counting
        if not self._output_ok(safe):
            self._send_damping("output_check", count=True, detail="a command failed the layer's own output check")
            return
        self._last_cmd_t = t
        self._damping = False
        self.robot.write(safe)
        self._last_safe = safe
        self._last_sent_t = t

    def advance(self, dt_s: float) -> None:
        t = self.time_s
        if self._last_cmd_t is not None and t - self._last_cmd_t > self.cfg.watchdog_s and not self._damping:
            self._send_damping("watchdog_damping", count=True,
                               detail=f"no command for {t - self._last_cmd_t:.3f} s > {self.cfg.watchdog_s} s")
        self.robot.advance(dt_s)

    # -- operator actions -------------------------------------------------------------------

    def estop(self, reason: str = "operator") -> None:
        """Latch damping now. Only ``clear_estop`` (an operator decision) releases it."""
        self.estopped = True
        self._send_damping("estop_damping", count=True, detail=f"e-stop: {reason}")

    def hold_damping(self, seconds: float, dt_s: float = 0.002) -> None:
        """Send damping for ``seconds`` (a steady stream the robot's watchdog accepts)."""
        t_end = self.time_s + seconds
        while self.time_s < t_end:
            self.read()
            self._send_damping("estop_damping", count=False)
            self.robot.advance(dt_s)

    def ramp_out(self, seconds: float, dt_s: float = 0.002) -> None:
        """Hold the last targets while the gains fade to damping over ``seconds``, then damp.
        On ``rt/arm_sdk`` the blend weight fades to 0 instead: the robot's own controller takes
        the arms back and nothing is damped."""
        last = self._last_safe
        if getattr(self.robot, "arm_sdk", False):
            self.robot.release_arm_sdk()
            t_end = self.time_s + max(seconds, getattr(self.robot, "arm_weight_ramp_s", 0.0))
            while last is not None and self.time_s < t_end:
                self.read()
                self.robot.write(last)
                self.robot.advance(dt_s)
            return
        t0 = self.time_s
        while last is not None and (a := (self.time_s - t0) / seconds) < 1.0:
            self.read()
            cmd = last.copy()
            m, s = cmd.motor_cmd, self.slots
            m.kp[s] *= 1 - a
            m.tau[s] *= 1 - a
            m.kd[s] = (1 - a) * m.kd[s] + a * self.cfg.damping_kd
            self.robot.write(cmd)
            self.robot.advance(dt_s)
        self._send_damping("estop_damping", count=False)

    def release_arm_sdk(self, seconds: float, dt_s: float = 0.002) -> None:
        """``rt/arm_sdk``: damping while the blend weight fades to 0 over ``seconds`` (the robot's own controller
        takes the arms back), then the weight stays 0."""
        self.robot.release_arm_sdk()
        t_end = self.time_s + seconds + 0.1
        while self.time_s < t_end:
            self.read()
            self._send_damping("estop_damping", count=False)  # carries the fading weight (the backend sets it)
            if getattr(self.robot, "arm_weight", 0.0) <= 0.0:
                break  # the last command went out at weight 0
            self.robot.advance(dt_s)

    def clear_estop(self) -> None:
        self.estopped = False

    def report(self) -> dict:
        out = {"counts": dict(self.counts), "estopped": self.estopped, "fallen": self.fallen,
               "faulted": self.faulted, "events": [e.as_dict() for e in self.log]}
        for k in ("watchdog_trips", "clock_faults"):  # the backend's own guards, where it has them
            if hasattr(self.robot, k):
                out[f"backend_{k}"] = getattr(self.robot, k)
        return out

    # -- internals ---------------------------------------------------------------------------

    def _note(self, kind: str, detail: str) -> None:
        self.counts[kind] += 1
        if len(self.log) < self.cfg.max_log:
            self.log.append(Intervention(self.time_s, kind, detail))

    def _measured_q(self) -> np.ndarray:
        if self._state is None:
            self._state = self._checked(self.robot.read())
        return self._state.motor_state.q[self._ix].astype(np.float32)

    def _checked(self, st: LowState) -> LowState:
        """``st``, or a copy with each invalid joint angle / velocity replaced by its last valid value (0 before
        any); invalid motors are noted in ``_bad`` (held in damping), a run of them latches the fault."""
        ms, s = st.motor_state, self._ix
        q, dq = ms.q[s], ms.dq[s]
        # NaN and inf fail every comparison: the range checks are the finiteness checks too
        ok = (q >= self.q_state_lo) & (q <= self.q_state_hi) & (np.abs(dq) <= self.dq_state_max)
        ok &= (ms.temperature[s] <= self._temp_max).all(axis=1)
        ok &= (ms.motorstate[s] & self._error_mask) == 0
        if ok.all():
            self._valid_q, self._valid_dq = q.copy(), dq.copy()
            if self._bad_run:
                self._bad[:] = False
                self._bad_run = 0
            return st
        bad = ~ok
        self._bad = bad
        self._bad_run += 1
        self._note("state_invalid", f"invalid angle, velocity, temperature or error bits on motors "
                                    f"{np.flatnonzero(bad).tolist()[:6]}")
        if self._bad_run >= self.cfg.max_bad_states and not self.faulted:
            self.faulted = True
            self._note("state_fault", f"{self._bad_run} invalid states in a row: damping, latched")
        fixed = copy.deepcopy(st)
        vq = self._valid_q if self._valid_q is not None else np.zeros(len(self.slots), np.float32)
        vdq = self._valid_dq if self._valid_dq is not None else np.zeros(len(self.slots), np.float32)
        fixed.motor_state.q[s] = np.where(bad, vq, q)
        fixed.motor_state.dq[s] = np.where(bad, vdq, dq)
        return fixed

    def _output_ok(self, cmd: LowCmd) -> bool:
        """Every field of every slot finite, gains within their caps, nothing beyond the G1's motors."""
        m, s = cmd.motor_cmd, self._ix
        for f in (m.q, m.dq, m.tau, m.kp, m.kd):
            if not np.isfinite(f).all() or f[self._rest].any():
                return False
        return not ((m.kp[s] > self.kp_cap + 1e-3).any() or (m.kd[s] > self.kd_cap + 1e-3).any())

    def _send_damping(self, kind: str, count: bool, detail: str = "") -> None:
        if count:
            self._note(kind, detail or kind)
        q = self._measured_q()
        self.robot.write(LowCmd.damping(q, self.kd_damp, self.slots))
        self._damping = True
        self._last_q = q

    def _sanitize(self, cmd: LowCmd, t: float) -> LowCmd | None:
        s = self._ix
        m = cmd.motor_cmd
        en = m.mode[s] == MOTOR_MODE_ENABLED
        every = bool(en.all())  # the usual case: no masking on the 500 Hz path
        vals = np.stack((m.q[s], m.dq[s], m.tau[s], m.kp[s], m.kd[s]))
        used = vals if every else vals[:, en]
        if not np.isfinite(used).all():
            bad = [f for f, row in zip(_FIELDS, used) if not np.isfinite(row).all()]
            self._note("rejected_nonfinite", f"non-finite {', '.join(bad)} on motors "
                       f"{np.flatnonzero(en & ~np.isfinite(vals).all(axis=0)).tolist()[:6]}")
            return None
        if (used[3:] < 0).any():
            self._note("rejected_negative_gain", "negative kp/kd")
            return None
        q_in, dq_in, tau_in, kp_in, kd_in = vals
        out = LowCmd(mode_pr=cmd.mode_pr, mode_machine=cmd.mode_machine)
        o = out.motor_cmd
        o.mode[s] = en  # MOTOR_MODE_ENABLED (1) where enabled, 0 elsewhere
        q = q_in if every else np.where(en, q_in, self._measured_q())
        qc = np.minimum(np.maximum(q, self.q_lo), self.q_hi)
        if (qc != q).any():
            self._note("q_clipped", f"targets outside joint limits on motors {np.flatnonzero(qc != q).tolist()[:6]}")
        prev = self._last_q if self._last_q is not None else self._measured_q()
        dt = max(t - self._last_sent_t, 0.002) if self._last_sent_t is not None else 0.002
        step = self.cfg.max_target_rate_rad_s * dt
        qr = np.minimum(np.maximum(qc, prev - step), prev + step)
        if (qr != qc).any():
            self._note("rate_limited", f"targets jump more than {step:.3f} rad on motors "
                       f"{np.flatnonzero(qr != qc).tolist()[:6]}")
        dq = np.minimum(np.maximum(dq_in, -self.dq_max), self.dq_max)
        if (dq != dq_in).any():
            self._note("dq_clipped", "target velocity over the velocity limit")
        tau = np.minimum(np.maximum(tau_in, -self.tau_max), self.tau_max)
        if (tau != tau_in).any():
            self._note("tau_clipped", "feed-forward torque over the torque limit")
        kp = np.minimum(kp_in, self.kp_cap)
        kd = np.minimum(kd_in, self.kd_cap)
        if (kp != kp_in).any() or (kd != kd_in).any():
            over = np.flatnonzero((kp != kp_in) | (kd != kd_in)).tolist()[:6]
            self._note("gain_clipped", f"gains over the joints' caps on motors {over}")
        if self._ramp_t0 is None:
            self._ramp_t0 = t
        ramp = min(1.0, max(0.0, (t - self._ramp_t0) / self.cfg.gain_ramp_s)) if self.cfg.gain_ramp_s > 0 else 1.0
        if ramp < 1.0:
            self.counts["gain_ramp"] += 1
            kp, kd = kp * ramp, np.maximum(kd * ramp, np.where(en, self.kd_damp * (1 - ramp), 0))
        if self._bad_run:  # a motor whose state is invalid: damping, at its last valid angle
            kp, kd, tau = np.where(self._bad, 0.0, kp), np.where(self._bad, self.kd_damp, kd), np.where(self._bad, 0.0, tau)
        if every:
            o.q[s], o.dq[s], o.tau[s], o.kp[s], o.kd[s] = qr, dq, tau, kp, kd
        else:  # a disabled motor goes out as zeros (its driver applies no torque; nothing the stack asked reaches it)
            o.q[s], o.dq[s], o.tau[s] = np.where(en, qr, 0.0), np.where(en, dq, 0.0), np.where(en, tau, 0.0)
            o.kp[s], o.kd[s] = np.where(en, kp, 0.0), np.where(en, kd, 0.0)
        self._last_q = qr.astype(np.float32)
        return out  # the slots beyond the G1's 29 motors stay zero (the DDS backend puts arm_sdk's weight in 29)
