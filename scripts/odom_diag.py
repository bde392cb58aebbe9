"""Diagnostic: leg odometry vs ground truth, per step (ground truth read here only, for printing).

For every anchor change (a sole lands / the other lifts off) it prints the new anchor vs the true
anchored sole point at that moment, and, for the foot that was the anchor, how far its true anchored point
moved while it was the anchor (slip), with its true yaw change; the base estimate error (est - truth)
is printed at each event.

usage: python scripts/odom_diag.py --seq "0.3,0,0,6" [--set walking.x=...] [--quiet]
"""
import argparse

import numpy as np

from control.kinematics import build_pin_model
from control.locomotion.walking import WalkingConfig, WalkingController
from models.config import apply_overrides, from_dict
from g1_stack.robot.mujoco_backend import MujocoRobot
from g1_stack.sim.monitors import ContactMonitor
from g1_stack.sim.scene import FlatParams, generate_scene
from g1_stack.sim.world import build_world
from models.g1 import constants as C

ap = argparse.ArgumentParser()
ap.add_argument("--seq", default="0.3,0,0,6")
ap.add_argument("--stand", type=float, default=1.0)
ap.add_argument("--after", type=float, default=1.5)
ap.add_argument("--set", action="append", default=[])
ap.add_argument("--quiet", action="store_true")
a = ap.parse_args()

cfg = from_dict(WalkingConfig, apply_overrides({}, a.set).get("walking", {}), "walking")
world = build_world(generate_scene("flat", FlatParams(), 0))
robot = MujocoRobot(world)
ctrl = WalkingController(build_pin_model(), world.joints, 0.002, cfg)
mon = ContactMonitor(world)
ctrl.reset(robot.read(), world.scene.robot_start_xy_yaw)
md, mm = robot.data, world.model
body = {s: mm.body(C.FOOT_BODIES[s]).id for s in ("left", "right")}
sc = np.array(C.SOLE_CENTER_M)

segs = []
t0 = a.stand
for s in a.seq.split(";"):
    vx, vy, wz, d = map(float, s.split(","))
    segs.append((t0, t0 + d, (vx, vy, wz)))
    t0 += d
t_end = t0 + a.after


def true_sole(s):
    """True world position of the point the odometry anchors (ctrl.odometry.contact_point), and the foot yaw."""
    R = md.xmat[body[s]].reshape(3, 3)
    return md.xpos[body[s]] + R @ (sc + ctrl.odometry.contact_point[s]), float(np.arctan2(R[1, 0], R[0, 0]))


od = ctrl.odometry
prev_anchor = {s: None for s in ("left", "right")}
anchored_at = {}
rows = []
while robot.time_s < t_end:
    t = robot.time_s
    cmd = (0, 0, 0)
    for s0, s1, c in segs:
        if s0 <= t < s1:
            cmd = c
    ctrl.set_command(*cmd)
    robot.write(ctrl.step(robot.read(), t))
    # after step(): anchors as the controller set them this tick (est from before the change)
    for s in ("left", "right"):
        an = od._anchor[s]
        was = prev_anchor[s]
        p, y = true_sole(s)
        if an is not None and was is None:
            anchored_at[s] = (t, p.copy(), y)
            if not a.quiet:
                e = an[:2] - p[:2]
                print(f"t={t:6.3f} {s[0]} anchored: err=({e[0]*1e3:+6.1f},{e[1]*1e3:+6.1f}) mm  z_true={p[2]*1e3:+.1f} mm")
        if an is None and was is not None and s in anchored_at:
            ta, pa, ya = anchored_at.pop(s)
            dp = p[:2] - pa[:2]
            e = was[:2] - p[:2]
            rows.append((t, s, dp[0], dp[1], y - ya))
            if not a.quiet:
                print(f"t={t:6.3f} {s[0]} lifted  : slip over {t-ta:.2f}s=({dp[0]*1e3:+6.1f},{dp[1]*1e3:+6.1f}) mm "
                      f"dyaw={np.degrees(y-ya):+5.1f} deg  anchor err at lift=({e[0]*1e3:+6.1f},{e[1]*1e3:+6.1f}) mm "
                      f"base err=({(od._last.q[0]-md.qpos[0])*1e3:+6.1f},{(od._last.q[1]-md.qpos[1])*1e3:+6.1f}) mm")
        prev_anchor[s] = None if an is None else an.copy()
    robot.advance(0.002)
    mon.update(md)
    if mon.fell:
        print("FELL", t)
        break
e = od._last.q[:2] - md.qpos[:2]
sl = np.array([r[2:4] for r in rows]) if rows else np.zeros((0, 2))
print(f"final base err (est - true) = ({e[0]:+.4f}, {e[1]:+.4f}) |{np.linalg.norm(e):.4f}| m, true travel "
      f"{np.linalg.norm(md.qpos[:2] - np.array(world.scene.robot_start_xy_yaw[:2])):.3f} m; "
      f"sum of anchored-sole slip ({sl[:,0].sum():+.4f}, {sl[:,1].sum():+.4f}) m over {len(rows)} stances")
