"""LIPM ZMP preview control (Kajita et al. 2003, with Katayama's integral-action form).

Cart-table model per horizontal axis: state x = [c, c_dot, c_ddot], input the CoM jerk u,
output the ZMP p = c - (h / g) c_ddot. With period dt:

    x+ = A x + B u,   A = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],  B = [dt^3/6, dt^2/2, dt]
    p  = C x,         C = [1, 0, -h/g]

The optimal preview law minimising sum Qe e^2 + R u^2 (e = p - p_ref), with an integrator on
e, is
    u_k = -Gi sum_{i<=k} e_i - Gx x_k - sum_{j=1..N} Gd_j p_ref(k + j),
the gains from the discrete algebraic Riccati equation of the augmented system (scipy).

Why preview control here: the footstep plan (from the velocity command) is known 1.6 s
ahead, and preview control turns it into a CoM trajectory whose ZMP stays on the planned
support, for both axes at once, with one matrix-vector product per tick. Balance feedback on
the measured state is added by the walking controller (DCM error -> CoP and step offsets).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

GRAVITY = 9.81


@dataclass(frozen=True)
class PreviewGains:
    dt: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Gi: float
    Gx: np.ndarray  # (3,)
    Gd: np.ndarray  # (N,) weights of p_ref(k+1) .. p_ref(k+N)


def preview_gains(dt: float, com_height_m: float, horizon_s: float = 1.6, qe: float = 1.0,
                  r: float = 1e-6) -> PreviewGains:
    A = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([[dt**3 / 6], [dt * dt / 2], [dt]])
    C = np.array([[1.0, 0.0, -com_height_m / GRAVITY]])
    A1 = np.block([[np.eye(1), C @ A], [np.zeros((3, 1)), A]])
    B1 = np.vstack([C @ B, B])
    Q1 = np.zeros((4, 4))
    Q1[0, 0] = qe
    R = np.array([[r]])
    P = solve_discrete_are(A1, B1, Q1, R)
    S = np.linalg.inv(R + B1.T @ P @ B1)
    K = S @ B1.T @ P @ A1
    Gi, Gx = float(K[0, 0]), K[0, 1:].copy()
    Ac = A1 - B1 @ K
    N = int(round(horizon_s / dt))
    X = -Ac.T @ P @ np.array([[1.0], [0.0], [0.0], [0.0]])
    Gd = np.zeros(N)
    for j in range(N):
        Gd[j] = (S @ B1.T @ X).item()
        X = Ac.T @ X
    return PreviewGains(dt, A, B.ravel(), C.ravel(), Gi, Gx, Gd)


class LipmPreview:
    """Two independent axes (x, y) sharing the gains; state (3, 2) = [c, c_dot, c_ddot] x axes."""

    def __init__(self, gains: PreviewGains, com_xy: np.ndarray):
        self.g = gains
        self.x = np.zeros((3, 2))
        self.x[0] = com_xy
        self.x0 = self.x.copy()  # state at the start of the current period
        self.e_sum = np.zeros(2)
        self.u = np.zeros(2)

    @property
    def horizon(self) -> int:
        return len(self.g.Gd)

    def zmp(self) -> np.ndarray:
        return self.g.C @ self.x

    def step(self, zmp_ref: np.ndarray) -> None:
        """Advance one period. ``zmp_ref`` (N + 1, 2): the reference now and over the horizon."""
        g = self.g
        self.e_sum += self.zmp() - zmp_ref[0]
        self.u = -g.Gi * self.e_sum - g.Gx @ self.x - g.Gd @ zmp_ref[1:len(g.Gd) + 1]
        self.x0 = self.x.copy()
        self.x = g.A @ self.x + np.outer(g.B, self.u)

    def shift(self, d_xy: np.ndarray) -> None:
        """Translate the planned CoM by ``d_xy`` (the plan's frame moved under it)."""
        self.x[0] += d_xy
        self.x0[0] += d_xy

    def sample(self, tau: float) -> np.ndarray:
        """State (3, 2) ``tau`` seconds into the period begun by the last ``step`` (constant jerk)."""
        c, v, a = self.x0
        t = tau
        return np.array([c + v * t + a * t * t / 2 + self.u * t**3 / 6, v + a * t + self.u * t * t / 2, a + self.u * t])
