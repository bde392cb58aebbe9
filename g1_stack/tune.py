"""``g1-stack tune``: derived PD gains, and a joint step-response tool.

The step response runs on the standing, balanced G1 (nothing holds it up): the balance
controller holds the stand posture while one joint's target steps by ``step_rad``; the
joint's angle and torque are recorded from LowState, as they would be on the robot, so the
sim and robot plots can be laid side by side.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pinocchio as pin

from control.balance import BalanceConfig, StandingBalance
from control.estimation import LegOdometry
from control.gains import analyse_step
from control.kinematics import build_pin_model
from models.g1 import constants as C

from models.g1.messages import MOTOR_MODE_ENABLED, LowCmd
from .robot.mujoco_backend import MujocoRobot
from .sim.scene import FlatParams, generate_scene
from .sim.world import build_world


def step_response(joint: str, step_rad: float, out_dir: Path, kp: float | None = None, kd: float | None = None,
                  duration_s: float = 1.5, t_step_s: float = 0.5):
    if joint not in C.JOINT_BY_NAME:
        raise ValueError(f"--joint {joint!r}: not a G1 joint; joints are: {', '.join(C.JOINT_NAMES)}")
    world = build_world(generate_scene("flat", FlatParams(), 0))
    robot = MujocoRobot(world)
    pm = build_pin_model()
    odo = LegOdometry(pm, world.joints)
    bal = StandingBalance(pm, world.joints, BalanceConfig())
    i = C.JOINT_BY_NAME[joint].motor
    if kp is not None:
        bal.kp[i] = kp
    if kd is not None:
        bal.kd[i] = kd
    st = robot.read()
    odo.reset(st, (0.0, 0.0, 0.0))
    est = odo.update(st)
    q_ref = est.q_motor.copy()
    q0 = float(q_ref[i])
    js = C.JOINT_BY_NAME[joint]
    if not js.q_min_rad <= q0 + step_rad <= js.q_max_rad:
        raise ValueError(f"--step {step_rad}: {joint} would leave its range [{js.q_min_rad}, {js.q_max_rad}] "
                         f"from {q0:.3f} rad")
    com_ref = pin.centerOfMass(pm, pm.createData(), est.q).copy()
    cmd = LowCmd()
    cmd.motor_cmd.mode[world.joints.motor] = MOTOR_MODE_ENABLED
    sl = world.joints.motor
    ts, qs, taus = [], [], []
    while robot.time_s < duration_s:
        st = robot.read()
        est = odo.update(st)
        target = q_ref.copy()
        if robot.time_s >= t_step_s:
            target[i] += step_rad
        out = bal.compute(est, target, np.zeros(29), com_ref)
        out.fill(cmd, sl)
        robot.write(cmd)
        robot.advance(0.002)
        ts.append(robot.time_s)
        qs.append(float(st.motor_state.q[i]))
        taus.append(float(st.motor_state.tau_est[i]))
    t, q, tau = map(np.array, (ts, qs, taus))
    res = analyse_step(t, q, tau, q0, step_rad, t_step_s, joint)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = asdict(res) | {"kp": float(bal.kp[i]), "kd": float(bal.kd[i]), "fell": bool(robot.data.qpos[2] < 0.5)}
    (out / f"step_{joint}.json").write_text(json.dumps(summary, indent=2))
    _plot(t, q, tau, q0, step_rad, t_step_s, summary, out / f"step_{joint}.png")
    return summary


def _plot(t, q, tau, q0, step, t_step, s, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    ax[0].plot(t, q, label="q (LowState)")
    ax[0].step([0, t_step, t[-1]], [q0, q0 + step, q0 + step], where="post", ls="--", label="target")
    rise = "n/a" if s["rise_time_s"] is None else f"{1e3 * s['rise_time_s']:.0f} ms"
    ax[0].set(ylabel="[rad]", title=f"{s['joint']} step {step} rad, kp {s['kp']:.0f} kd {s['kd']:.2f}: rise {rise}, "
                                    f"overshoot {s['overshoot_pct']:.1f} %, reversals {s['chatter_reversals']}")
    ax[0].legend()
    ax[1].plot(t, tau)
    ax[1].set(xlabel="t [s]", ylabel="tau [N m]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
