"""Walker stage 5, balance feedback on the footsteps: the measured DCM error moves the swing target (step
adjustment), and the DCM plan moves with it, which is what recovers pushes while walking; where the landing cannot go
as far as the error asks, the swing lands sooner (step timing)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import Annotated, ConfigError, Fraction, NonNegative, Positive, Range

from . import gait as G

MIN_FEET_APART_M = 0.15  # an adjusted swing target lands at least this far across the stance sole


@dataclass
class StepAdjustConfig:
    """``walking.step_adjust``. The swing target moves by k x (the DCM error against the plan with the nominal
    foothold, past the per-axis deadband) / s, s the reference DCM's shift per metre of foothold, so the reference
    takes that share of the error (``StepAdjuster.adjust``)."""

    k: Annotated[float, Range(lo=0.0, zero="off")] = 0.3
    # the gain on errors behind the stance sole's forward axis (a shorter or backward step) and the most such a step
    # moves back [m] (0: k and max_m)
    k_back: Annotated[float, Range(lo=0.0, zero="k")] = 0.6
    # ... from the end of the gait's fast-walking speeds on (``gait.fast_speed_m_s``), faded to linearly (0: k)
    k_back_fast: Annotated[float, Range(lo=0.0, zero="k")] = 0.6
    max_back_m: Annotated[float, Range(lo=0.0, zero="max_m")] = 0.25
    # the gain on errors across the stance sole (0: k): the ankle holds +-1.5 cm across against +-7 cm along, so the
    # share the step leaves to it sideways stays in the DCM for several steps
    k_across: Annotated[float, Range(lo=0.0, zero="k")] = 0.5
    deadband_m: tuple[float, float] = (0.06, 0.04)  # along and across the stance sole
    from_frac: Fraction = 0.15  # fraction of the swing before which the target is not moved
    until_frac: Fraction = 0.6  # fraction of the swing after which the target freezes
    max_m: NonNegative = 0.12
    # the adjusted target moves at most this fast [m/s]: without it the target can jump back and forth within a
    # swing where the error crosses the deadband
    rate_m_s: Annotated[float, Range(lo=0.0, zero="at once")] = 0.0
    # an adjusted landing at most this far from the stance sole along it (or the nominal distance, if longer) [m]
    max_reach_m: Annotated[float, Range(lo=0.0, zero="no limit")] = 0.31
    # ... and across it: a lateral push needs a wider step
    max_reach_across_m: Annotated[float, Range(lo=0.0, zero="max_reach_m")] = 0.40
    # step timing: where the landing cannot go as far as the error asks (clipped to max_m or the reach, or into the
    # stance leg), the swing lands sooner: an error growing as exp(omega t) needs ln(asked / allowed) / omega less
    # time to fit the step. Time-warped (its progress kept, the rest run faster), never lengthened; at least
    # min_swing_s long and min_swing_left_s after the decision; only while the commanded planar speed is at most
    # timing_max_speed_m_s (0: any speed)
    timing: bool = True
    timing_max_speed_m_s: Annotated[float, Range(lo=0.0, zero="any speed")] = 0.35
    min_swing_s: Positive = 0.22
    min_swing_left_s: Positive = 0.06
    timing_deficit_m: NonNegative = 0.01  # the landing this much short of what is asked before it comes sooner

    def validate(self, path: str) -> None:
        if not all(x >= 0 for x in self.deadband_m):
            raise ConfigError(f"{path}.deadband_m: must be two numbers >= 0 (along, across), got "
                              f"{list(self.deadband_m)}")


class StepAdjuster:
    """The swing target of the current step: ``nominal`` (the gait's) plus ``offset``."""

    def __init__(self, cfg: StepAdjustConfig, gait: G.GaitParams, w: float, dt_s: float):
        self.cfg, self.gait, self.w, self.dt = cfg, gait, w, dt_s
        self.offset = np.zeros(2)
        self.nominal: np.ndarray | None = None

    def new_swing(self, ph: G.Phase) -> None:
        self.offset = np.zeros(2)
        self.nominal = ph.swing_to.copy()

    def active(self, ph: G.Phase, t_in: float) -> bool:
        """Whether the target may move now (its window of the swing, the gain on)."""
        cfg = self.cfg
        return cfg.from_frac * ph.dur <= t_in <= cfg.until_frac * ph.dur and cfg.k > 0

    def adjust(self, ph: G.Phase, t_in: float, plan, e_xi_filt: np.ndarray, turn: float, command: np.ndarray) -> float:
        """Move the swing target on the DCM plan ``plan``; returns ``t_in`` (step timing may warp it).

        The reference DCM moves by s delta when the next foothold moves by delta (``DcmPlan.landing_sensitivity``),
        so the error against the plan with the nominal foothold is e_nom = e + s R(turn) delta, and delta = k
        R(turn)^T e_nom / s (past a deadband) takes the fraction k of it into the step; the ankle keeps the rest.
        Behind the stance sole's forward axis ``k_back`` and ``max_back_m`` replace k and the cap where set; over the
        gait's fast-walking speeds the gain behind fades to ``k_back_fast``."""
        cfg = self.cfg
        s = plan.landing_sensitivity(max(ph.dur - t_in, 0.0), self.gait.double_support_s)
        Rt = G.rot(turn)
        e_nom = e_xi_filt + s * (Rt @ self.offset)
        # per axis of the stance sole (measured yaw = planned + turn): the ankle takes forward errors over +-7 cm of
        # sole, sideways over +-1.5 cm
        Rs = G.rot(ph.feet[ph.to][2] + turn)
        el = Rs.T @ e_nom
        db = np.asarray(cfg.deadband_m, float)
        el = np.sign(el) * np.maximum(np.abs(el) - db, 0.0)
        back = el[0] < 0
        if back and cfg.k_back > 0:  # its own gain behind the plan (called only with k > 0) ...
            a = self.gait.fast_share(command)  # ... fading to k_back_fast over the fast-walking speeds
            kb = (1.0 - a) * cfg.k_back + a * (cfg.k_back_fast or cfg.k)
            el = np.array([kb / cfg.k * el[0], el[1]])
        if cfg.k_across > 0:
            el = np.array([el[0], cfg.k_across / cfg.k * el[1]])
        off = cfg.k * (Rt.T @ (Rs @ el)) / max(s, 1e-3)
        asked = off.copy()
        cap = cfg.max_back_m if back and cfg.max_back_m > 0 else cfg.max_m
        n = float(np.linalg.norm(off))
        if n > cap:
            off *= cap / n
        if cfg.max_reach_m > 0:
            off *= self.reach_share(ph, off)
        if cfg.rate_m_s > 0:
            dv = off - self.offset
            lim = cfg.rate_m_s * self.dt
            n = float(np.linalg.norm(dv))
            if n > lim:
                off = self.offset + dv * (lim / n)
        self.set_target(ph, off)
        if cfg.timing:
            t_in = self.land_sooner(ph, t_in, asked, self.offset, command)
        return t_in

    def reach_share(self, ph: G.Phase, off: np.ndarray) -> float:
        """The share t in [0, 1] of ``off`` that keeps the landing within ``max_reach_m`` of the stance sole along it
        and ``max_reach_across_m`` across it (an ellipse in the sole's frame, grown to hold the nominal landing if
        that lies outside): |S (d + t off)| = r with S scaling the across axis."""
        cfg = self.cfg
        st = ph.feet[ph.to]
        R = G.rot(st[2])
        rx = cfg.max_reach_m
        ry = cfg.max_reach_across_m or rx
        S = np.array([1.0, rx / ry])
        d = S * (R.T @ (self.nominal[:2] - st[:2]))
        o = S * (R.T @ off)
        r = max(rx, float(np.linalg.norm(d)))
        a, b, c = o @ o, 2 * d @ o, d @ d - r * r
        if a > 1e-12 and a + b + c > 0:
            return float(max((-b + np.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a), 0.0))
        return 1.0

    def land_sooner(self, ph: G.Phase, t_in: float, asked: np.ndarray, allowed: np.ndarray,
                    command: np.ndarray) -> float:
        """Shorten the rest of the swing by ln(|asked| / |allowed|) / omega against the nominal schedule (the
        duration the swing was planned with) when the landing could not go where the DCM error asks, and the
        commanded speed is at most ``timing_max_speed_m_s`` (where set). Time-warped: the phase clock and the swing's
        duration scale together, so the swing's progress t_in / dur stays and the rest runs faster. Returns the
        (warped) ``t_in``."""
        cfg = self.cfg
        if float(np.linalg.norm(asked - allowed)) < cfg.timing_deficit_m:
            return t_in
        if 0 < cfg.timing_max_speed_m_s < float(np.hypot(*command[:2])):
            return t_in
        ratio = float(np.linalg.norm(asked)) / max(float(np.linalg.norm(allowed)), 0.02)
        progress = t_in / ph.dur
        left_nominal = (1.0 - progress) * ph.planned_dur
        left_now = ph.dur - t_in
        floor = max(cfg.min_swing_left_s, (1.0 - progress) * cfg.min_swing_s)
        want = max(left_nominal - np.log(max(ratio, 1.0)) / self.w, floor)
        if want < left_now - 1e-6:
            k = want / left_now
            ph.dur *= k
            t_in *= k
        return t_in

    def set_target(self, ph: G.Phase, off: np.ndarray) -> None:
        """The swing target at the nominal one plus ``off``, the feet kept ``MIN_FEET_APART_M`` apart sideways."""
        st = ph.feet[ph.to]
        R = G.rot(st[2])
        target = self.nominal.copy()
        target[:2] += off
        rel = R.T @ (target[:2] - st[:2])
        sgn = G.SIGN[G.OTHER[ph.to]]
        rel[1] = sgn * max(sgn * rel[1], MIN_FEET_APART_M)
        target[:2] = st[:2] + R @ rel
        ph.swing_to = target
        self.offset = target[:2] - self.nominal[:2]
