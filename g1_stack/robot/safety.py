"""Safety layer between the stack and any robot (in-process sim, DDS sim server, real G1).

Every LowCmd the stack writes passes through ``SafetyLayer.write``; what reaches the robot is:

- rejected whole (the last safe command is held) when an enabled motor's q, dq, tau, kp or
  kd is NaN/Inf or a gain is negative;
- joint targets clipped into the joint limits, target velocity to the velocity limits,
  feed-forward torque to the torque limits, gains to ``[0, max_kp]`` / ``[0, max_kd]``;
- joint targets rate-limited: each moves at most ``max_target_rate_rad_s`` from the last
  target sent (from the measured angle at start);
- gains ramped from damping (kp 0, kd ``damping_kd``) to the commanded ones over
  ``gain_ramp_s`` at start and after every damping episode, so motors never snap back at
  full gain (lerobot #3684); the feed-forward torque is not ramped (it carries gravity);
- replaced by damping (kp 0, kd ``damping_kd``, tau 0) when the stack's commands go stale
  (no write for ``watchdog_s`` of robot time: checked in ``advance``), on e-stop (latched
  until ``clear_estop``), and on a fall (IMU tilt over ``fall_tilt_rad``, latched).

Each intervention is counted by kind in ``counts`` and logged (first ``max_log`` events).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import Annotated, NonNegative, Positive, Range
from models.g1 import constants as C

from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd, LowState

NM = C.NUM_MOTORS
KINDS = ("rejected_nonfinite", "rejected_negative_gain", "q_clipped", "dq_clipped", "tau_clipped", "gain_clipped",
         "rate_limited", "watchdog_damping", "estop_damping", "fall_damping", "gain_ramp")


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


@dataclass
class Intervention:
    t_s: float
    kind: str
    detail: str

    def as_dict(self) -> dict:
        return {"t_s": round(self.t_s, 4), "kind": self.kind, "detail": self.detail}


def _tilt_rad(quat_wxyz: np.ndarray) -> float:
    w, x, y, z = (float(v) for v in quat_wxyz)
    n = w * w + x * x + y * y + z * z
    if not np.isfinite(n) or n < 1e-9:
        return float("nan")
    zz = 1.0 - 2.0 * (x * x + y * y) / n  # body z axis . world z
    return float(np.arccos(np.clip(zz, -1.0, 1.0)))


class SafetyLayer:
    """A ``Robot`` that wraps another and makes every command it forwards safe."""

    def __init__(self, robot, config: SafetyConfig | None = None, motor_slots: np.ndarray | None = None):
        self.robot = robot
        self.cfg = config or SafetyConfig()
        self.slots = np.arange(NM) if motor_slots is None else np.asarray(motor_slots)
        j = C.JOINTS
        m = self.cfg.q_margin_rad
        self.q_lo = np.array([j[i].q_min_rad + m for i in range(NM)], dtype=np.float32)
        self.q_hi = np.array([j[i].q_max_rad - m for i in range(NM)], dtype=np.float32)
        self.dq_max = np.array([j[i].dq_max_rad_s for i in range(NM)], dtype=np.float32)
        self.tau_max = np.array([j[i].tau_max_nm for i in range(NM)], dtype=np.float32)
        self._rest = np.setdiff1d(np.arange(C.NUM_MOTOR_SLOTS), self.slots)  # slots passed through as they are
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

    def __getattr__(self, name):  # everything else (data, rejected_cmds, ...) is the wrapped robot's
        if name == "robot":
            raise AttributeError(name)
        return getattr(self.robot, name)

    # -- Robot interface --------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self.robot.time_s

    def read(self) -> LowState:
        st = self.robot.read()
        self._state = st
        tilt = _tilt_rad(st.imu_state.quaternion)
        if not self.fallen and (not np.isfinite(tilt) or tilt > self.cfg.fall_tilt_rad):
            self.fallen = True
            self._note("fall_damping", f"pelvis tilt {tilt:.2f} rad > {self.cfg.fall_tilt_rad} rad: damping, latched")
        return st

    def write(self, cmd: LowCmd) -> None:
        t = self.time_s
        self._last_cmd_t = t
        if self.estopped or self.fallen:
            self._send_damping("estop_damping" if self.estopped else "fall_damping", count=False)
            return
        recovering = self._damping
        if recovering:  # back from damping: the gains ramp in again
            self._ramp_t0 = t
        safe = self._sanitize(cmd, t)
        if safe is None:
            if self._last_q is None or recovering:
                self._send_damping("rejected_nonfinite", count=False)
            return  # else the robot holds the last safe command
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

    def clear_estop(self) -> None:
        self.estopped = False

    def report(self) -> dict:
        return {"counts": dict(self.counts), "estopped": self.estopped, "fallen": self.fallen,
                "events": [e.as_dict() for e in self.log]}

    # -- internals ---------------------------------------------------------------------------

    def _note(self, kind: str, detail: str) -> None:
        self.counts[kind] += 1
        if len(self.log) < self.cfg.max_log:
            self.log.append(Intervention(self.time_s, kind, detail))

    def _measured_q(self) -> np.ndarray:
        if self._state is None:
            self._state = self.robot.read()
        return self._state.motor_state.q[self.slots].astype(np.float32)

    def _send_damping(self, kind: str, count: bool, detail: str = "") -> None:
        if count:
            self._note(kind, detail or kind)
        q = self._measured_q()
        self.robot.write(LowCmd.damping(q, self.cfg.damping_kd, self.slots))
        self._damping = True
        self._last_q = q

    def _sanitize(self, cmd: LowCmd, t: float) -> LowCmd | None:
        s = self.slots
        m = cmd.motor_cmd
        en = m.mode[s] == MOTOR_MODE_ENABLED
        vals = {f: getattr(m, f)[s] for f in ("q", "dq", "tau", "kp", "kd")}
        finite = np.isfinite(np.stack(list(vals.values()))[:, en])  # one check on the 500 Hz path ...
        bad = [] if finite.all() else [f for f, ok in zip(vals, finite) if not ok.all()]  # ... names if it fails
        if bad:
            self._note("rejected_nonfinite", f"non-finite {', '.join(bad)} on motors "
                       f"{np.flatnonzero(en & ~np.all([np.isfinite(vals[f]) for f in bad], axis=0)).tolist()[:6]}")
            return None
        if (np.minimum(vals["kp"], vals["kd"])[en] < 0).any():
            self._note("rejected_negative_gain", "negative kp/kd")
            return None
        out = LowCmd(mode_pr=cmd.mode_pr, mode_machine=cmd.mode_machine)
        o = out.motor_cmd
        o.mode[s] = np.where(en, MOTOR_MODE_ENABLED, 0)
        q = np.where(en, vals["q"], self._measured_q())
        qc = np.clip(q, self.q_lo, self.q_hi)
        if np.any(qc != q):
            self._note("q_clipped", f"targets outside joint limits on motors {np.flatnonzero(qc != q).tolist()[:6]}")
        prev = self._last_q if self._last_q is not None else self._measured_q()
        dt = max(t - self._last_sent_t, 0.002) if self._last_sent_t is not None else 0.002
        step = self.cfg.max_target_rate_rad_s * dt
        qr = np.clip(qc, prev - step, prev + step)
        if np.any(qr != qc):
            self._note("rate_limited", f"targets jump more than {step:.3f} rad on motors "
                       f"{np.flatnonzero(qr != qc).tolist()[:6]}")
        dq = np.clip(vals["dq"], -self.dq_max, self.dq_max)
        if np.any(dq != vals["dq"]):
            self._note("dq_clipped", "target velocity over the velocity limit")
        tau = np.clip(vals["tau"], -self.tau_max, self.tau_max)
        if np.any(tau != vals["tau"]):
            self._note("tau_clipped", "feed-forward torque over the torque limit")
        kp = np.minimum(vals["kp"], self.cfg.max_kp)
        kd = np.minimum(vals["kd"], self.cfg.max_kd)
        if np.any(kp != vals["kp"]) or np.any(kd != vals["kd"]):
            self._note("gain_clipped", f"gains over kp {self.cfg.max_kp} / kd {self.cfg.max_kd}")
        if self._ramp_t0 is None:
            self._ramp_t0 = t
        ramp = float(np.clip((t - self._ramp_t0) / self.cfg.gain_ramp_s, 0.0, 1.0)) if self.cfg.gain_ramp_s > 0 else 1.0
        if ramp < 1.0:
            self.counts["gain_ramp"] += 1
            kp, kd = kp * ramp, np.maximum(kd * ramp, np.where(en, self.cfg.damping_kd * (1 - ramp), 0))
        o.q[s], o.dq[s], o.tau[s], o.kp[s], o.kd[s] = np.where(en, qr, 0.0), dq, tau, kp, kd
        self._last_q = qr.astype(np.float32)
        # slots beyond the G1's 29 motors pass through untouched (arm_sdk's weight lives in slot 29)
        if len(self._rest):
            for f in ("mode", "q", "dq", "tau", "kp", "kd"):
                v = getattr(m, f)[self._rest]
                getattr(o, f)[self._rest] = np.where(np.isfinite(v), v, 0)  # non-finite: 0, i.e. nothing asked
        return out
