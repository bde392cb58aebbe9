"""Walker stage 3, the CoM reference: from the DCM of the footstep plan.

The gait gives the ZMP reference z_0 .. z_N over the horizon (``gait.zmp_preview``, period dt). The DCM
xi = c + c_dot / omega obeys xi_dot = omega (xi - z); its only bounded solution for that ZMP is the backward
recursion xi_k = z_k + a (xi_{k+1} - z_k), a = exp(-omega dt), with xi_N = z_N (the plan at rest at the horizon's
end; the truncation error is a^N, 0.2 % for 1.6 s), i.e. one dot product:

    xi_0 = sum_k (1 - a) a^k z_k + a^N z_N.

The CoM follows it stably, c_dot = omega (xi - c), integrated in closed form over each period with z held at z_0
(``sample``): the CoM stays continuous when the plan changes and the DCM jumps with it. Within an unchanged plan the
recursion is exact, and the reference is the LIPM solution ZMP preview control converges to (with the ZMP on z).

The reference DCM is recomputed from the footsteps every period, so a footstep moved to catch a push (step
adjustment) moves the reference DCM with it at once, by s delta (``landing_sensitivity``), and the reference CoM
follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.config import NonNegative, Positive

from ..numeric import clamp
from . import gait as G
from .dcm import com_after, dcm_after, omega


@dataclass
class ComPlanConfig:
    """``walking.com``: the CoM plan."""

    height_m: Positive = 0.66  # walking CoM height (the LIPM's)
    height_rate_m_s: NonNegative = 0.05  # how fast the CoM height moves to a new goal (``set_com_height``)
    dt_s: Positive = 0.012  # the plan's period, sampled in between at the control rate (6 ticks: a multiple of 3)
    horizon_s: Positive = 1.6  # the footstep plan looked ahead


class DcmPlan:
    """``step(zmp_ref)`` once per period, ``sample(tau)`` in between."""

    def __init__(self, dt: float, w: float, horizon_n: int, com_xy: np.ndarray):
        if not (dt > 0 and w > 0 and horizon_n >= 1):
            raise ValueError(f"DcmPlan: dt, omega > 0 and horizon_n >= 1 required, got {dt}, {w}, {horizon_n}")
        self.dt, self.w, self.n = float(dt), float(w), int(horizon_n)
        a = np.exp(-self.w * self.dt)
        self.weights = np.empty(self.n + 1)
        self.weights[:-1] = (1.0 - a) * a ** np.arange(self.n)
        self.weights[-1] = a**self.n
        self._t = np.arange(self.n + 1) * self.dt  # the samples' times
        c = np.asarray(com_xy, float)
        self.c0, self.xi0, self.z = c.copy(), c.copy(), c.copy()

    @property
    def horizon(self) -> int:
        return self.n

    def dcm_of(self, zmp_ref: np.ndarray) -> np.ndarray:
        """The plan's DCM at the first sample of ``zmp_ref`` (N + 1, 2)."""
        return self.weights @ np.asarray(zmp_ref, float)[: self.n + 1]

    def landing_sensitivity(self, t_touchdown_s: float, ramp_s: float) -> float:
        """d xi_0 / d p: how far the DCM moves per metre the next foothold (and every later one with it) moves,
        when the ZMP reaches it over a ramp of ``ramp_s`` starting ``t_touchdown_s`` from now."""
        alpha = np.clip((self._t - t_touchdown_s) / max(ramp_s, 1e-9), 0.0, 1.0)
        return float(self.weights @ alpha)

    def step(self, zmp_ref: np.ndarray) -> None:
        """Start a period: the CoM where the last one ended, the DCM from the plan, the ZMP held at z_0."""
        c_end = self.sample(self.dt)[0]
        self.c0 = c_end
        self.xi0 = self.dcm_of(zmp_ref)
        self.z = np.asarray(zmp_ref[0], float).copy()

    def sample(self, tau: float) -> np.ndarray:
        """State (3, 2) = [c, c_dot, c_ddot] ``tau`` seconds into the period (LIPM with the ZMP at z_0)."""
        xi = dcm_after(self.xi0, self.z, self.w, tau)
        c = com_after(self.c0, self.xi0, self.z, self.w, tau)
        cd = self.w * (xi - c)
        return np.array([c, cd, self.w**2 * (c - self.z)])


class ComPlanner:
    """The CoM reference each control tick: the DCM plan restarted every ``dt_s`` from the gait's ZMP reference,
    sampled in between; the CoM height ramped to its goal."""

    def __init__(self, cfg: ComPlanConfig, gait: G.GaitParams, control_dt_s: float):
        self.cfg, self.gait, self.dt = cfg, gait, control_dt_s
        self.w = omega(cfg.height_m)
        self.n_sub = max(1, int(round(cfg.dt_s / control_dt_s)))
        self.horizon_n = int(round(cfg.horizon_s / cfg.dt_s))
        self._chain = G.PhaseChain()  # the preview's phases after the current one

    def reset(self, com: np.ndarray) -> None:
        self.plan = DcmPlan(self.cfg.dt_s, self.w, self.horizon_n, com[:2])
        self.tick = 0
        self.z = float(com[2])
        self.z_goal = self.cfg.height_m

    def update(self, ph: G.Phase, t_in: float, command: np.ndarray):
        """(c_ref, cd_ref, cdd_ref, zmp_ref) (2,) each, horizontal [m, m/s, m/s^2, m]."""
        sub = self.tick % self.n_sub
        if sub == 0:
            self.plan.step(G.zmp_preview(ph, t_in, command, self.gait, self.cfg.dt_s, self.plan.horizon + 1, self._chain))
        x = self.plan.sample(sub * self.dt)
        self.tick += 1
        c_ref, cd_ref, cdd_ref = x[0], x[1], x[2]
        zmp_ref = c_ref - cdd_ref / self.w**2
        dz = self.cfg.height_rate_m_s * self.dt
        self.z += float(clamp(self.z_goal - self.z, -dz, dz))
        return c_ref, cd_ref, cdd_ref, zmp_ref
