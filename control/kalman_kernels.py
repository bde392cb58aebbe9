"""The IMU-leg Kalman filter's prediction and correction as compiled kernels (numba): the same equations as numpy
ops on 15x15 matrices, without the ~1 us of interpreter overhead each of those ~40 small operations cost per tick.
State order: IMU position (0:3), velocity (3:6), left and right contact points (6:9, 9:12), accelerometer bias
(12:15). Compiled for these exact types when this module is first imported (before any control loop starts; a
call with other types is a TypeError, never a compile in the loop), and cached beside this file (or in numba's user
cache where that is read-only)."""

from __future__ import annotations

import numpy as np
from numba import njit

GRAVITY = np.array([0.0, 0.0, -9.81])


@njit("void(float64[::1], float64[:, ::1], float64[:, ::1], float64, float64[:, ::1], float64[::1], float64[::1])",
      cache=True)
def kf_predict(x, P, F, dt, R, acc, Q):
    """x, P in place: constant acceleration from the bias-corrected specific force turned by R (3x3), plus
    gravity; F (15x15, identity but for the blocks set here) is scratch; Q: the process noise's diagonal (15,)."""
    f = acc - x[12:15]
    a = R @ f + GRAVITY
    for i in range(3):
        x[i] += x[3 + i] * dt + 0.5 * a[i] * dt * dt
        x[3 + i] += a[i] * dt
        F[i, 3 + i] = dt
        for j in range(3):
            F[i, 12 + j] = -0.5 * R[i, j] * dt * dt
            F[3 + i, 12 + j] = -R[i, j] * dt
    P[:, :] = F @ P @ F.T
    for i in range(15):
        P[i, i] += Q[i]


@njit("void(float64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1], int64[:, ::1], int64[::1], "
      "float64, boolean[::1])", cache=True)
def kf_correct(x, P, H, Rn, z, rows, blocks, slip_gate, slipping):
    """x, P in place from the measurement z = H x + noise (covariance Rn). ``rows[k]``: contact k's three position
    rows of z, ``blocks[k]``: its state block's first index. A contact whose innovation's Mahalanobis distance
    (squared) exceeds ``slip_gate`` slips (``slipping[k]`` set): its prior is widened by its innovation's squared
    norm before the update. Joseph form."""
    y = z - H @ x
    HP = H @ P
    S = HP @ H.T + Rn
    n = rows.shape[0]
    widened = False
    for k in range(n):
        r = rows[k]
        Sk = np.empty((3, 3))
        ya = np.empty(3)
        for i in range(3):
            ya[i] = y[r[i]]
            for j in range(3):
                Sk[i, j] = S[r[i], r[j]]
        d2 = ya @ np.linalg.solve(Sk, ya)
        slipping[k] = d2 > slip_gate
        if slipping[k]:
            widened = True
            b = blocks[k]
            w = ya @ ya
            for i in range(3):
                P[b + i, b + i] += w
    if widened:
        HP = H @ P
        S = HP @ H.T + Rn
    K = np.linalg.solve(S, HP).T.copy()
    x += K @ y
    IKH = np.eye(15) - K @ H
    P[:, :] = IKH @ P @ IKH.T + K @ Rn @ K.T
