"""Experiment: run the walking controller closed loop on flat ground and print per-phase numbers.

usage: python scripts/walk_try.py --vx 0.2 --time 8 [--set k_cop=0.5 ...] [--video out.mp4]
Ground truth (MuJoCo qpos, site positions) is read here for printing only.
"""
import argparse
import time

import numpy as np

from control.kinematics import build_pin_model
from control.locomotion.walking import WalkingConfig, WalkingController
from g1_stack.robot.mujoco_backend import MujocoRobot
from g1_stack.sim.monitors import ContactMonitor
from g1_stack.sim.scene import FlatParams, generate_scene
from g1_stack.sim.world import build_world
from models.g1 import constants as C

ap = argparse.ArgumentParser()
ap.add_argument("--vx", type=float, default=0.2)
ap.add_argument("--vy", type=float, default=0.0)
ap.add_argument("--wz", type=float, default=0.0)
ap.add_argument("--time", type=float, default=8.0)
ap.add_argument("--stand", type=float, default=1.0)
ap.add_argument("--stop", type=float, default=1e9, help="command zero after this time")
ap.add_argument("--set", nargs="*", default=[])
ap.add_argument("--video", default="")
ap.add_argument("--every", action="store_true", help="print every 50 ms instead of per phase")
a = ap.parse_args()

cfg = WalkingConfig()
for kv in a.set:
    k, v = kv.split("=")
    obj = cfg
    parts = k.split(".")
    for p in parts[:-1]:
        obj = getattr(obj, p)
    cur = getattr(obj, parts[-1])
    setattr(obj, parts[-1], type(cur)(eval(v)) if not isinstance(cur, tuple) else tuple(eval(v)))

world = build_world(generate_scene("flat", FlatParams(), 0))
robot = MujocoRobot(world)
ctrl = WalkingController(build_pin_model(), world.joints, 0.002, cfg)
mon = ContactMonitor(world)
ctrl.reset(robot.read(), world.scene.robot_start_xy_yaw)
rec = None
if a.video:
    from g1_stack.sim.video import VideoRecorder
    rec = VideoRecorder(world.model, a.video)
md = robot.data
pel = world.model.body("pelvis").id
site = {s: world.model.site(C.FOOT_SITES[s]).id for s in ("left", "right")}
last_phase = None
wall = time.perf_counter()
x0 = md.qpos[0]
t_fall = None
while robot.time_s < a.time:
    t = robot.time_s
    if t >= a.stand and t < a.stop:
        ctrl.set_command(a.vx, a.vy, a.wz)
    else:
        ctrl.set_command(0, 0, 0)
    cmd = ctrl.step(robot.read(), t)
    robot.write(cmd)
    robot.advance(0.002)
    mon.update(md)
    if rec:
        rec.maybe_capture(md, md.xpos[pel])
    dg = ctrl.diag
    key = (dg["phase"], dg["steps"])
    if (a.every and robot.tick % 25 == 0) or (not a.every and key != last_phase):
        last_phase = key
        R = md.xmat[pel].reshape(3, 3)
        rpy = np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(R[2, 0]), np.arctan2(R[1, 0], R[0, 0])])
        com_true = md.subtree_com[pel]
        feet = {s: md.site_xpos[site[s]] for s in site}
        fy = {s: np.arctan2(md.site_xmat[site[s]][3], md.site_xmat[site[s]][0]) for s in site}
        print(f"t={t:6.3f} {dg['phase']:5s} st={dg['stance'][0]} n={dg['steps']:2d} z={md.qpos[2]:.3f} "
              f"r/p/y={rpy[0]:+.3f}/{rpy[1]:+.3f}/{rpy[2]:+.3f} vx={md.qvel[0]:+.3f} vy={md.qvel[1]:+.3f} "
              f"com_ref=({dg['com_ref'][0]:+.3f},{dg['com_ref'][1]:+.3f}) com_est=({dg['com'][0]:+.3f},{dg['com'][1]:+.3f}) "
              f"com_true=({com_true[0]:+.3f},{com_true[1]:+.3f}) exi=({dg['e_xi'][0]:+.3f},{dg['e_xi'][1]:+.3f}) "
              f"L=({feet['left'][0]:+.3f},{feet['left'][1]:+.3f},{feet['left'][2]:.3f}) R=({feet['right'][0]:+.3f},{feet['right'][1]:+.3f},{feet['right'][2]:.3f}) yawL/R={fy['left']:+.3f}/{fy['right']:+.3f}")
    if mon.fell:
        t_fall = t
        print("FELL at", t)
        break
if rec:
    rec.close()
el = time.perf_counter() - wall
print(f"sim {robot.time_s:.2f}s wall {el:.1f}s rtf {robot.time_s/el:.2f} fell={mon.fell} dx={md.qpos[0]-x0:.3f} dy={md.qpos[1]:.3f} "
      f"steps={ctrl.steps} clamp_steps={robot.clamp_steps}")
