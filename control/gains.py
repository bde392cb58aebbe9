"""PD gains from each joint's inertia, a natural frequency and a damping ratio.

A joint driven by kp (q* - q) - kd dq with effective inertia J behaves as a second-order system
with natural frequency omega = sqrt(kp / J) and damping ratio zeta = kd / (2 sqrt(kp J)), so

    kp = J omega^2,        kd = 2 zeta J omega.

J is the motor's reflected inertia (MJCF ``armature``: rotor inertia times gear ratio squared)
plus what the joint moves: the diagonal of the joint-space mass matrix M(q) at the standing
posture includes both (MuJoCo adds armature to M's diagonal).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from models.g1 import constants as C


@dataclass(frozen=True)
class GainRow:
    joint: str
    armature: float  # [kg m^2]
    inertia: float  # M_ii at the posture, armature included [kg m^2]
    kp: float  # [N m / rad]
    kd: float  # [N m s / rad]
    default_kp: float
    default_kd: float


def pd_from_inertia(inertia: float, omega_rad_s: float, zeta: float) -> tuple[float, float]:
    """(kp, kd) giving natural frequency ``omega_rad_s`` and damping ratio ``zeta``."""
    return inertia * omega_rad_s**2, 2.0 * zeta * inertia * omega_rad_s


def derive_gains(model: mujoco.MjModel, qpos: np.ndarray, omega_hz: float, zeta: float,
                 reflected_only: bool = False) -> list[GainRow]:
    """Gains for every motor at ``qpos`` (MuJoCo order). ``reflected_only`` uses armature alone."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)  # MuJoCo 4 signature: (m, d, dst)
    w = 2 * np.pi * omega_hz
    rows = []
    for js in C.JOINTS:
        dof = model.joint(js.name).dofadr[0]
        arm = float(model.dof_armature[dof])
        J = arm if reflected_only else float(M[dof, dof])
        kp, kd = pd_from_inertia(J, w, zeta)
        rows.append(GainRow(js.name, arm, float(M[dof, dof]), kp, kd, js.kp, js.kd))
    return rows


def format_gains(rows: list[GainRow], omega_hz: float, zeta: float, reflected_only: bool) -> str:
    basis = "armature (reflected inertia) only" if reflected_only else "M_ii at the stand posture (armature + links)"
    lines = [f"kp = J (2 pi f)^2, kd = 2 zeta J (2 pi f) with f = {omega_hz} Hz, zeta = {zeta}, J = {basis}",
             f"{'joint':<28}{'armature':>10}{'M_ii':>9}{'J used':>9}{'kp':>9}{'kd':>8}{'default kp':>12}{'kd':>7}"]
    for r in rows:
        J = r.armature if reflected_only else r.inertia
        lines.append(f"{r.joint:<28}{r.armature:>10.4f}{r.inertia:>9.4f}{J:>9.4f}{r.kp:>9.1f}{r.kd:>8.2f}"
                     f"{r.default_kp:>12.1f}{r.default_kd:>7.2f}")
    return "\n".join(lines)


@dataclass
class StepResponse:
    joint: str
    step_rad: float
    rise_time_s: float | None  # 10 % -> 90 % of the step
    overshoot_pct: float
    settling_time_s: float | None  # to within 2 % of the step, for good
    steady_state_error_rad: float
    chatter_reversals: int  # velocity sign reversals after settling (ringing / chatter)
    torque_rms_after_settle_nm: float


def analyse_step(t: np.ndarray, q: np.ndarray, tau: np.ndarray, q0: float, step: float, t_step: float,
                 joint: str) -> StepResponse:
    """Rise time, overshoot, settling, steady-state error and chatter of a recorded step."""
    y = (q - q0) / step  # normalised: 0 before, 1 at the target
    after = t >= t_step
    ta, ya = t[after] - t_step, y[after]

    def first(cond):
        idx = np.flatnonzero(cond)
        return float(ta[idx[0]]) if idx.size else None

    t10, t90 = first(ya >= 0.1), first(ya >= 0.9)
    rise = None if t10 is None or t90 is None else t90 - t10
    overshoot = max(0.0, float(ya.max() - 1.0) * 100.0)
    outside = np.flatnonzero(np.abs(ya - 1.0) > 0.02)
    settle = None if outside.size and outside[-1] == len(ya) - 1 else (float(ta[outside[-1] + 1]) if outside.size else 0.0)
    sse = float(abs(q[-1] - (q0 + step)))
    reversals, tau_rms = 0, 0.0
    if settle is not None:
        m = ta >= settle
        dq = np.diff(q[after][m])
        s = np.sign(dq[np.abs(dq) > 1e-7])
        reversals = int(np.sum(s[1:] != s[:-1])) if s.size > 1 else 0
        ta_m = tau[after][m]
        tau_rms = float(np.sqrt(np.mean((ta_m - ta_m.mean()) ** 2))) if ta_m.size else 0.0
    return StepResponse(joint, step, rise, overshoot, settle, sse, reversals, tau_rms)
