"""The compiled steps of ``estimation.ImuLegFilter`` (numba): the same array operations in the same order as numpy
would run them (the matrix products and solves through the same BLAS/LAPACK calls), without numpy's per-call
overhead, which is most of a 15-state filter's cost at 500 Hz.

Both are compiled for their one signature when this module is imported (seconds the first time, then loaded from
numba's cache next to this file), never on a control tick; arguments of another type or layout raise TypeError."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit("f8[:, ::1](f8[::1], f8[:, ::1], f8[:, ::1], f8[::1], f8, f8[:, ::1], f8[::1], f8[::1])", cache=True)
def predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, q_diag: np.ndarray, dt: float, R: np.ndarray,
            acc: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Propagate ``x`` (in place) and return the new covariance: p += v dt + a dt^2 / 2, v += a dt with
    a = R (acc - b) + g; ``F`` is the identity but for the blocks set here (kept between calls), ``q_diag`` the process
    noise."""
    a = R @ (acc - x[12:15]) + g
    x[0:3] += x[3:6] * dt + 0.5 * a * dt * dt
    x[3:6] += a * dt
    for i in range(3):
        F[i, 3 + i] = dt
    F[0:3, 12:15] = -0.5 * R * dt * dt
    F[3:6, 12:15] = -R * dt
    P = F @ P @ F.T
    for i in range(15):
        P[i, i] += q_diag[i]
    return P


@njit("f8[:, ::1](f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], i8[:, ::1], i8[::1], f8, b1[::1])",
      cache=True)
def correct(x: np.ndarray, P: np.ndarray, H: np.ndarray, noise: np.ndarray, z: np.ndarray, gate: np.ndarray,
            slots: np.ndarray, slip_gate: float, slipping: np.ndarray) -> np.ndarray:
    """Update ``x`` (in place) with the measurement ``z = H x + noise`` and return the new covariance (Joseph form).
    Each contact ``k`` (its measurement rows ``gate[k]``, its state rows ``slots[k]:slots[k] + 3``) whose
    innovation's chi^2 exceeds ``slip_gate`` is flagged in ``slipping[k]`` and its prior widened by the innovation
    before the update."""
    y = z - H @ x
    HP = H @ P
    S = HP @ H.T + noise
    any_slip = False
    for k in range(gate.shape[0]):
        g = gate[k]
        Sk = np.empty((3, 3))
        yk = np.empty(3)
        for i in range(3):
            yk[i] = y[g[i]]
            for j in range(3):
                Sk[i, j] = S[g[i], g[j]]
        s = np.linalg.solve(Sk, yk)
        d2 = yk[0] * s[0] + yk[1] * s[1] + yk[2] * s[2]
        slipping[k] = d2 > slip_gate
        if slipping[k]:
            any_slip = True
            w = yk @ yk
            for i in range(3):
                P[slots[k] + i, slots[k] + i] += w
    if any_slip:
        HP = H @ P
        S = HP @ H.T + noise
    K = np.linalg.solve(S, HP).T
    x += K @ y
    IKH = np.eye(15) - K @ H
    return IKH @ P @ IKH.T + K @ noise @ K.T

