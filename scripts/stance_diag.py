"""Experiment: per single-support numbers of a walk, from the simulator's ground truth (printing only).

For each single support: the stance sole's yaw change, its centre of pressure (CoP) across the sole (+ toward the
other foot) and the load on its outer contacts, the ground's yaw torque on the sole about the CoP against the
sole's torsional friction capacity there (sum of mu N_i |r_i|), the CoP the controller asked for and its DCM
feedback part, and the CoM across the stance sole: truth, the controller's estimate, its reference and the
reference robot's. A summary line per time window averages them.

usage: python scripts/stance_diag.py scenarios/walk_sequence.yaml [key=value ...] [--seed N] [--windows 3:5.5,6:10]
"""
import argparse
from pathlib import Path

import mujoco
import numpy as np

from control.locomotion import walking as W
from g1_stack.robot import mujoco_backend as MB
from g1_stack.scenario import load_scenario
from g1_stack.sim import monitors as M
from g1_stack.tasks.walk import run_walk
from models.g1 import constants as C

ap = argparse.ArgumentParser()
ap.add_argument("scenario")
ap.add_argument("overrides", nargs="*")
ap.add_argument("--seed", type=int, default=0)
ap.add_argument("--windows", default="3:5.5,6:10")
ap.add_argument("--mu", type=float, default=1.0, help="friction coefficient for the capacity (floor/foot max)")
a = ap.parse_args()

scn = load_scenario(a.scenario, a.overrides)
G = {"ctrl": None, "robot": None, "model": None, "rows": [], "cur": None}


def _wrap(cls, name, hook):
    orig = getattr(cls, name)

    def f(self, *args, **kw):
        hook(self)
        return orig(self, *args, **kw)
    setattr(cls, name, f)


_wrap(W.WalkingController, "step", lambda s: G.__setitem__("ctrl", s))
_wrap(MB.MujocoRobot, "step", lambda s: G.__setitem__("robot", s))
_orig_init, _orig_update = M.ContactMonitor.__init__, M.ContactMonitor.update


def _init(self, world, *args, **kw):
    _orig_init(self, world, *args, **kw)
    G["model"] = world.model


def _in_sole(c, side, p):
    cen, yaw = c._sole_pose(side)
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    inward = -1.0 if side == "left" else 1.0
    return inward * (R.T @ (np.asarray(p)[:2] - cen))[1]


def _update(self, d):
    _orig_update(self, d)
    c, model, rb = G["ctrl"], G["model"], G["robot"]
    if c is None:
        return
    dg = c.diag
    key = (dg["phase"], dg["steps"])
    if G["cur"] is None or G["cur"]["key"] != key:
        if G["cur"] is not None:
            G["rows"].append(G["cur"])
        G["cur"] = {"key": key, "t0": d.time, "stance": dg["stance"]}
    cur = G["cur"]
    if dg["phase"] != "ss":
        return
    s = dg["stance"]
    add = lambda k, v: cur.setdefault(k, []).append(v)  # noqa: E731
    sid = model.site(C.FOOT_SITES[s]).id
    R, p = d.site_xmat[sid].reshape(3, 3), d.site_xpos[sid]
    add("yaw", np.arctan2(R[1, 0], R[0, 0]))
    body = model.body(C.FOOT_BODIES[s]).id
    f6 = np.zeros(6)
    pts, forces = [], []
    for i in range(d.ncon):
        con = d.contact[i]
        b1, b2 = model.geom_bodyid[con.geom1], model.geom_bodyid[con.geom2]
        if body in (b1, b2):
            mujoco.mj_contactForce(model, d, i, f6)
            fw = con.frame.reshape(3, 3).T @ f6[:3]
            pts.append(con.pos.copy())
            forces.append(-fw if b1 == body else fw)
    if forces and sum(f[2] for f in forces) > 1.0:
        P, F = np.array(pts), np.array(forces)
        cop = (P * F[:, 2:3]).sum(0) / F[:, 2].sum()
        inward = -1.0 if s == "left" else 1.0
        lat = (R.T @ (P - p).T).T[:, 1] * inward  # + toward the other foot
        add("cop_in", inward * (R.T @ (cop - p))[1])
        add("outer_load", F[lat < 0, 2].sum() / F[:, 2].sum())
        add("tz", abs(sum(np.cross(q - cop, f)[2] for q, f in zip(P, F))))
        add("cap", sum(a.mu * f[2] * np.linalg.norm((q - cop)[:2]) for q, f in zip(P, F)))
    add("cmd_cop_in", _in_sole(c, s, dg["cop"]))
    add("fb_in", _in_sole(c, s, c.odometry.sole_world(s)[:2] + c.cfg.k_cop * np.asarray(dg["e_xi"])))
    sole_true = p[:2] + R[:2, :2] @ np.array(C.SOLE_CENTER_M[:2])
    cen, yaw = c._sole_pose(s)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    inward = -1.0 if s == "left" else 1.0
    add("com_true", inward * (Rz.T @ (d.subtree_com[1][:2] - sole_true))[1])
    add("com_est", _in_sole(c, s, dg["com"]))
    add("com_ref", inward * (Rz.T @ (np.asarray(dg["com_ref"][:2]) - c.phase.feet[s][:2]))[1])
    j = 2 if s == "left" else 8  # stance hip yaw motor
    add("hipyaw_tau", abs(rb._tau_applied[j]))


M.ContactMonitor.__init__, M.ContactMonitor.update = _init, _update
m = run_walk(scn, a.seed, Path("/tmp/stance_diag"))
rows = [r for r in G["rows"] if r["key"][0] == "ss" and len(r.get("yaw", [])) >= 5]
mean = lambda r, k: float(np.mean(r.get(k, [np.nan])))  # noqa: E731
print("   t  stance dyaw[rad] CoPin[cm] outer tz/cap[Nm] | cmdCoPin fbIn[cm] | CoM in: true est ref [cm]")
for r in rows:
    y = np.unwrap(r["yaw"])
    print(f"{r['t0']:6.2f} {r['stance']:5s} {y[-1] - y[0]:+.3f} {100 * mean(r, 'cop_in'):+5.1f} {mean(r, 'outer_load'):.2f} "
          f"{np.max(r.get('tz', [0])):5.1f}/{mean(r, 'cap'):4.1f} | {100 * mean(r, 'cmd_cop_in'):+5.1f} "
          f"{100 * mean(r, 'fb_in'):+5.1f} | {100 * mean(r, 'com_true'):+5.1f} {100 * mean(r, 'com_est'):+5.1f} "
          f"{100 * mean(r, 'com_ref'):+5.1f}")
for w in a.windows.split(","):
    lo, hi = map(float, w.split(":"))
    rr = [r for r in rows if lo <= r["t0"] < hi]
    if rr:
        avg = lambda f: float(np.mean([f(r) for r in rr]))  # noqa: E731
        print(f"window {lo:g}-{hi:g} s ({len(rr)} stances): |dyaw| {avg(lambda r: abs(np.unwrap(r['yaw'])[-1] - np.unwrap(r['yaw'])[0])):.3f} rad, "
              f"ground yaw torque max {avg(lambda r: np.max(r.get('tz', [0]))):.1f} N m vs capacity {avg(lambda r: mean(r, 'cap')):.1f}, "
              f"DCM feedback CoP {100 * avg(lambda r: mean(r, 'fb_in')):+.1f} cm inward, "
              f"CoM true - ref {100 * avg(lambda r: mean(r, 'com_true') - mean(r, 'com_ref')):+.1f} cm inward")
print({k: m[k] for k in ("fell", "fall_time_s", "vel_tracking_rms", "yaw_rate_tracking_rms")})
