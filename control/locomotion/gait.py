"""Gait schedule: footsteps from the velocity command and the ZMP reference they imply.

A walk is a sequence of phases: ``stand`` (ZMP midway between the soles, no end), ``ds``
(double support: the ZMP moves linearly from one point to another) and ``ss`` (single
support: the ZMP on the stance sole while the other foot swings to its target). The same
function (``next_phase``) makes the decision at every phase boundary and builds the preview
horizon, so the CoM planned ahead always matches what the gait will do (as long as the
command holds).

Foot poses are (x, y, yaw) of the sole centre on the floor, in the odometry (world) frame.

Footsteps from a command (vx, vy, wz) in the heading frame, step period T = T_ss + T_ds (T_ss shorter at speed,
``GaitParams.single_support_for``):
the swing foot lands at the stance foot + R(yaw') [vx T, s (W + extra)], yaw' = yaw + wz T,
with s = +1 for the left foot, W the nominal distance between the soles and extra = 2 vy T
when the swing foot is on the side the robot moves to (0 otherwise): the leading foot opens,
the trailing one closes, and the feet never cross.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from models.config import ConfigError, NonNegative, Positive

from ..numeric import clamp

OTHER = {"left": "right", "right": "left"}
SIGN = {"left": 1.0, "right": -1.0}


@dataclass
class GaitParams:
    # 0.35 + 0.08 s steps: short enough for 0.5 m/s and 0.2 m/s lateral within max_lateral_extra_m, and enough steps
    # to catch pushes
    single_support_s: Positive = 0.35
    double_support_s: Positive = 0.08
    # stand -> walk: the ZMP stays centred this long first (the CoM plan's anticipation), then moves onto the first
    # stance foot over start_shift_s
    start_hold_s: NonNegative = 0.4
    start_shift_s: Positive = 0.6
    final_shift_s: Positive = 0.4  # last touchdown -> stand: the ZMP moves back to the centre
    width_m: Positive = 0.237  # nominal lateral distance between the sole centres
    max_forward_m: Positive = 0.32
    max_backward_m: NonNegative = 0.15
    max_lateral_extra_m: NonNegative = 0.2  # more (the full 0.2 m/s at 0.6 s steps) fell in closed loop
    max_step_yaw_rad: Positive = 0.35
    stop_speed_m_s: NonNegative = 0.015
    stop_yaw_rate: NonNegative = 0.03
    # fast walking: above fast_speed_m_s[0] forward the single support shortens, linearly, to fast_single_support_s
    # at fast_speed_m_s[1] and beyond (shorter, quicker steps); nothing changes up to 0.5 m/s (docs/walking.md)
    fast_single_support_s: Positive = 0.28
    fast_speed_m_s: tuple = (0.5, 0.6)

    @property
    def step_period_s(self) -> float:
        """The nominal step period (walking at up to ``fast_speed_m_s[0]``)."""
        return self.single_support_s + self.double_support_s

    def fast_share(self, cmd: np.ndarray) -> float:
        """How far the command is into fast walking: 0 up to ``fast_speed_m_s[0]`` forward, 1 from ``[1]``, linear
        between."""
        lo, hi = self.fast_speed_m_s
        return float(clamp((abs(cmd[0]) - lo) / max(hi - lo, 1e-9), 0.0, 1.0))

    def single_support_for(self, cmd: np.ndarray) -> float:
        """The single support's duration for the command: ``single_support_s``, shortened at speed."""
        a = self.fast_share(cmd)
        return (1.0 - a) * self.single_support_s + a * min(self.fast_single_support_s, self.single_support_s)

    def validate(self, path: str) -> None:
        lo_hi = self.fast_speed_m_s
        if len(lo_hi) != 2 or not all(isinstance(x, (int, float)) for x in lo_hi) or not 0 <= lo_hi[0] <= lo_hi[1]:
            raise ConfigError(f"{path}.fast_speed_m_s: must be two speeds 0 <= from <= to [m/s], got {lo_hi}")


@dataclass
class Phase:
    kind: str  # stand | ds | ss
    dur: float
    zmp0: np.ndarray
    zmp1: np.ndarray
    to: str = "left"  # ds: the side the ZMP moves to (next stance); ss: the stance side
    final: bool = False  # ds: the last shift before standing
    hold: float = 0.0  # ds: the ZMP stays at zmp0 this long before moving
    swing_from: np.ndarray | None = None  # ss: lift-off pose of the swing foot (x, y, yaw)
    swing_to: np.ndarray | None = None  # ss: its target pose
    feet: dict = field(default_factory=dict)  # planted foot poses at the start of the phase
    # the duration the phase was planned with (0: ``dur``); step timing shortens ``dur`` as the swing runs, and the
    # cadence depends on the command, which may change mid-swing, so this is the swing's own nominal schedule
    planned_dur: float = 0.0

    def __post_init__(self) -> None:
        if self.planned_dur <= 0:
            self.planned_dur = self.dur

    def zmp_at(self, t: float) -> np.ndarray:
        if self.kind != "ds" or self.dur <= 0:
            return self.zmp0
        a = clamp((t - self.hold) / max(self.dur - self.hold, 1e-9), 0.0, 1.0)
        return (1 - a) * self.zmp0 + a * self.zmp1

    def zmp_at_many(self, ts: np.ndarray) -> np.ndarray:
        """``zmp_at`` at each of ``ts`` (n,) -> (n, 2), the same arithmetic element by element."""
        if self.kind != "ds" or self.dur <= 0:
            return np.broadcast_to(self.zmp0, (len(ts), 2))
        a = np.clip((ts - self.hold) / max(self.dur - self.hold, 1e-9), 0.0, 1.0)[:, None]
        return (1 - a) * self.zmp0 + a * self.zmp1


def rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def wrap(a: float) -> float:
    return float(np.arctan2(np.sin(a), np.cos(a)))


def moving(cmd: np.ndarray, p: GaitParams) -> bool:
    return bool(np.hypot(cmd[0], cmd[1]) > p.stop_speed_m_s or abs(cmd[2]) > p.stop_yaw_rate)


def mid(feet: dict) -> np.ndarray:
    return 0.5 * (feet["left"][:2] + feet["right"][:2])


def square_pose(stance: np.ndarray, swing_side: str, p: GaitParams) -> np.ndarray:
    """Where the swing foot stands beside the stance foot (feet parallel)."""
    xy = stance[:2] + rot(stance[2]) @ np.array([0.0, SIGN[swing_side] * p.width_m])
    return np.array([xy[0], xy[1], stance[2]])


def is_square(feet: dict, p: GaitParams, tol_m: float = 0.01, tol_rad: float = 0.03) -> bool:
    sq = square_pose(feet["right"], "left", p)
    return bool(np.linalg.norm(feet["left"][:2] - sq[:2]) < tol_m and abs(wrap(feet["left"][2] - sq[2])) < tol_rad)


def step_target(stance: np.ndarray, swing_side: str, cmd: np.ndarray, p: GaitParams) -> np.ndarray:
    """Landing pose of the swing foot for the command (see module docstring)."""
    if not moving(cmd, p):
        return square_pose(stance, swing_side, p)
    T = p.single_support_for(cmd) + p.double_support_s
    s = SIGN[swing_side]
    dyaw = float(clamp(cmd[2] * T, -p.max_step_yaw_rad, p.max_step_yaw_rad))
    yaw = stance[2] + dyaw
    dx = float(clamp(cmd[0] * T, -p.max_backward_m, p.max_forward_m))
    extra = float(clamp(2 * cmd[1] * T, -p.max_lateral_extra_m, p.max_lateral_extra_m))
    lateral = s * p.width_m + (extra if s * extra > 0 else 0.0)
    # the step is measured in the frame halfway between the two feet's headings
    xy = stance[:2] + rot(stance[2] + 0.5 * dyaw) @ np.array([dx, lateral])
    return np.array([xy[0], xy[1], yaw])


def first_stance(cmd: np.ndarray) -> str:
    """Step first with the foot on the side the command goes to (left for +vy or +wz)."""
    if abs(cmd[1]) > 1e-3:
        return "right" if cmd[1] > 0 else "left"
    if abs(cmd[2]) > 1e-3:
        return "right" if cmd[2] > 0 else "left"
    return "right"


def next_phase(ph: Phase, feet: dict, cmd: np.ndarray, p: GaitParams) -> Phase:
    """The phase after ``ph`` (``feet``: planted foot poses once ``ph`` is over)."""
    feet = {k: v.copy() for k, v in feet.items()}
    if ph.kind == "stand":
        if not moving(cmd, p):
            return replace(ph, feet=feet)
        st = first_stance(cmd)
        return Phase("ds", p.start_hold_s + p.start_shift_s, mid(feet), feet[st][:2].copy(), to=st, feet=feet,
                     hold=p.start_hold_s)
    if ph.kind == "ds":
        if ph.final:
            m = mid(feet)
            return Phase("stand", np.inf, m, m, feet=feet)
        st = ph.to
        sw = OTHER[st]
        target = step_target(feet[st], sw, cmd, p)
        z = feet[st][:2].copy()
        return Phase("ss", p.single_support_for(cmd), z, z, to=st, swing_from=feet[sw].copy(), swing_to=target, feet=feet)
    # ss: the swing foot has landed on its target
    st, sw = ph.to, OTHER[ph.to]
    feet[sw] = ph.swing_to.copy()
    if not moving(cmd, p) and is_square(feet, p):
        return Phase("ds", p.final_shift_s, feet[st][:2].copy(), mid(feet), to=sw, final=True, feet=feet)
    return Phase("ds", p.double_support_s, feet[st][:2].copy(), feet[sw][:2].copy(), to=sw, feet=feet)


def feet_after(ph: Phase) -> dict:
    feet = {k: v.copy() for k, v in ph.feet.items()}
    if ph.kind == "ss":
        feet[OTHER[ph.to]] = ph.swing_to.copy()
    return feet


class PhaseChain:
    """The phases after one phase as ``next_phase`` builds them, kept while that phase's footholds, swing target and
    the command are unchanged: the ZMP preview runs every plan period and otherwise rebuilds the same phases each
    time. ``next_phase`` reads nothing else of a phase (its ``dur``, which step timing shortens, is not read)."""

    def __init__(self) -> None:
        self._ph: Phase | None = None
        self._key: tuple = ()
        self._after: list[Phase] = []
        self._rows: tuple | None = None  # _after's ZMP segments as arrays (``segments``)

    def after(self, ph: Phase, i: int, cmd: np.ndarray, p: GaitParams) -> Phase:
        """The ``i``-th phase after ``ph`` (0: the next one)."""
        if i == 0:
            key = (ph.kind, ph.to, ph.final, None if ph.swing_to is None else ph.swing_to.tobytes(),
                   tuple(v.tobytes() for v in ph.feet.values()), np.asarray(cmd, float).tobytes(), id(p))
            if ph is not self._ph or key != self._key:
                self._ph, self._key, self._after, self._rows = ph, key, [], None
        while len(self._after) <= i:
            cur = self._after[-1] if self._after else self._ph
            self._after.append(next_phase(cur, feet_after(cur), cmd, p))
            self._rows = None
        return self._after[i]

    def segments(self, n: int) -> tuple:
        """(dur, zmp0, zmp1, hold, ramps) of the first ``n`` phases after: arrays, one row each (``ramps``: the ZMP
        moves, a ``ds`` of positive duration)."""
        if self._rows is None:
            self._rows = _segments(self._after)
        return tuple(r[:n] for r in self._rows)


def _segments(phases: list[Phase]) -> tuple:
    def col(f, shape):
        return np.array([f(q) for q in phases], float).reshape(shape)

    return (col(lambda q: q.dur, -1), col(lambda q: q.zmp0, (-1, 2)), col(lambda q: q.zmp1, (-1, 2)),
            col(lambda q: q.hold, -1), col(lambda q: q.kind == "ds" and q.dur > 0, -1).astype(bool))


def zmp_preview(ph: Phase, t_in: float, cmd: np.ndarray, p: GaitParams, dt: float, n: int,
                chain: PhaseChain | None = None) -> np.ndarray:
    """ZMP reference (n, 2) at t_in, t_in + dt, ... following the schedule from ``ph`` (``chain``: the phases after
    ``ph``, kept from the last call). A sample belongs to the phase it is more than 1 ns before the end of
    (``Phase.zmp_at`` of the time into it); a ``stand`` holds to the end."""
    chain = chain if chain is not None else PhaseChain()
    ts = t_in + dt * np.arange(n)
    # the phases the horizon reaches: ph, then the chain's, up to the one holding the last sample
    m, end, cur = 0, ph.dur if ph.kind != "stand" else np.inf, ph
    while end - 1e-9 <= ts[-1]:
        cur = chain.after(ph, m, cmd, p)
        m += 1
        end = end + cur.dur if cur.kind != "stand" else np.inf
    dur, z0, z1, hold, ramps = chain.segments(m)
    dur = np.concatenate([[ph.dur if ph.kind != "stand" else np.inf], dur])  # a chain's stand is built with inf
    ends = np.cumsum(dur)
    j = np.searchsorted(ends - 1e-9, ts, side="right")
    tl = ts - np.concatenate([[0.0], ends[:-1]])[j]  # the time into each sample's phase
    z0 = np.concatenate([[ph.zmp0], z0])[j]
    z1 = np.concatenate([[ph.zmp1], z1])[j]
    hold = np.concatenate([[ph.hold], hold])[j]
    dur = dur[j]
    a = np.clip((tl - hold) / np.maximum(dur - hold, 1e-9), 0.0, 1.0)
    a = np.where(np.concatenate([[ph.kind == "ds" and ph.dur > 0], ramps])[j], a, 0.0)[:, None]
    return (1 - a) * z0 + a * z1
