"""Walking tasks, closed loop in MuJoCo: ``walk`` (a list of velocity commands, optional
pushes) and ``follow_path`` (waypoints in the world frame, obstacles in the scene).

The controller sees LowState only; its path follower uses the controller's own odometry.
Ground truth (MuJoCo qpos/qvel, contacts) is read here for the metrics only:

- ``vel_tracking_rms``: planar base velocity in the (true) heading frame vs the command, with
  the velocity averaged over one gait cycle (two steps, a centred window): a walking robot's
  pelvis sways sideways and surges forward within each step by design, and the command is a
  mean velocity. Samples within 1 s after a command change (and whose window reaches back
  across the change) are left out. ``vel_tracking_rms_instant`` is the same with the raw
  velocity, for reference.
- ``yaw_rate_tracking_rms``: the same for the yaw rate.
- ``foot_slip_m``: the largest horizontal travel of a foot during one floor contact.
- pushes are applied by the simulator as instant base velocity changes (a disturbance, not
  support); nothing holds the robot up.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from control.kinematics import base_velocity_world, base_yaw, build_pin_model
from control.locomotion.commands import CommandLimiter, PathFollower
from control.locomotion.gait import rot
from control.locomotion.walking import WalkingController
from models.g1 import constants as C

from ..robot.factory import RobotOptions, make_robot
from ..scenario import Push, Scenario, WalkCommand, WalkSim
from ..sim.monitors import ClearanceMonitor, ContactMonitor
from ..sim.scene import generate_scene
from ..sim.world import build_world


class _SlipMonitor:
    """Horizontal travel of each foot while it touches the floor (ground truth)."""

    def __init__(self, world):
        m = world.model
        self.world = world
        self.site = {s: m.site(C.FOOT_SITES[s]).id for s in ("left", "right")}
        self.body = {s: m.body(C.FOOT_BODIES[s]).id for s in ("left", "right")}
        self.start = {"left": None, "right": None}
        self.max_slip = 0.0
        self.total = 0.0
        self._last = {"left": None, "right": None}

    def update(self, data) -> None:
        m = self.world.model
        touching = {"left": False, "right": False}
        for i in range(data.ncon):
            c = data.contact[i]
            for s, b in self.body.items():
                if (m.geom_bodyid[c.geom1] == b and c.geom2 == self.world.floor_geom) or \
                   (m.geom_bodyid[c.geom2] == b and c.geom1 == self.world.floor_geom):
                    touching[s] = True
        for s in ("left", "right"):
            p = data.site_xpos[self.site[s]][:2].copy()
            if touching[s]:
                if self.start[s] is None:
                    self.start[s] = p
                else:
                    self.max_slip = max(self.max_slip, float(np.linalg.norm(p - self.start[s])))
                    self.total += float(np.linalg.norm(p - self._last[s]))
                self._last[s] = p
            else:
                self.start[s] = None


def _clearance_to_obstacles(world) -> ClearanceMonitor:
    """Minimum distance between any robot geom and obstacles/walls/tables (truth)."""
    return ClearanceMonitor(world, 1.0, world.robot_geoms, ("obstacle", "wall", "table"))


def _yaw_of(data) -> float:
    w, x, y, z = data.qpos[3:7]
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _tracking(t, v_true, cmd, change_times, window_s, exclude_s=1.0):
    """RMS of (window-averaged true - commanded) over the samples kept (see module docstring)."""
    t = np.asarray(t)
    n = len(t)
    if n < 3:
        return float("nan"), float("nan")
    dt = float(np.median(np.diff(t)))
    half = max(1, int(round(0.5 * window_s / dt)))
    csum = np.concatenate([np.zeros((1, v_true.shape[1])), np.cumsum(v_true, axis=0)])
    keep, avg = [], []
    for i in range(half, n - half):
        ti = t[i]
        if any(tc - 1e-9 <= ti < tc + exclude_s or (tc <= ti + 0.5 * window_s and ti - 0.5 * window_s < tc)
               for tc in change_times):
            continue
        keep.append(i)
        avg.append((csum[i + half + 1] - csum[i - half]) / (2 * half + 1))
    if not keep:
        return float("nan"), float("nan")
    keep = np.array(keep)
    e_avg = np.array(avg) - cmd[keep]
    e_raw = v_true[keep] - cmd[keep]
    return float(np.sqrt(np.mean(np.sum(e_avg**2, axis=1)))), float(np.sqrt(np.mean(np.sum(e_raw**2, axis=1))))


def draw_sequence(spec, seed: int, t0_s: float = WalkSim.stand_before_s) -> tuple[list[WalkCommand], list[Push]]:
    """Commands and pushes drawn from ``seed`` by ``spec`` (``RandomCommands``); the commands start at ``t0_s``."""
    rng = np.random.default_rng([seed, 0x5EC])
    sgn = lambda: float(rng.choice((-1.0, 1.0)))  # noqa: E731
    cmds = []
    for _ in range(spec.count):
        kind = str(rng.choice(spec.kinds))
        vx = vy = wz = 0.0
        if kind == "forward":
            vx = rng.uniform(0.1, max(spec.max_vx, 0.1))
        elif kind == "backward":
            vx = -rng.uniform(0.05, max(spec.max_backward, 0.05))
        elif kind == "lateral":
            vy = sgn() * rng.uniform(0.05, max(spec.max_vy, 0.05))
        elif kind == "turn":
            wz = sgn() * rng.uniform(0.2, max(spec.max_wz, 0.2))
        elif kind == "mixed":
            vx = rng.uniform(0.3, 0.8) * spec.max_vx
            vy, wz = (sgn() * rng.uniform(0.3, 0.8) * m for m in (spec.max_vy, spec.max_wz))
        cmds.append(WalkCommand(vx=round(float(vx), 3), vy=round(float(vy), 3), wz=round(float(wz), 3),
                                duration_s=round(float(rng.uniform(*spec.duration_s)), 2)))
    return cmds, _draw_pushes(spec, rng, t0_s, sum(c.duration_s for c in cmds))


def _draw_pushes(spec, rng, t0: float, total_s: float) -> list[Push]:
    """Push times at least ``push_gap_s`` apart inside [t0 + 1, t0 + total - 1]."""
    lo, hi = t0 + 1.0, t0 + total_s - 1.0
    times: list[float] = []
    for _ in range(200):
        if len(times) == spec.pushes or hi <= lo:
            break
        t = float(rng.uniform(lo, hi))
        if all(abs(t - u) >= spec.push_gap_s for u in times):
            times.append(t)
    out = []
    for t in sorted(times):
        a = float(rng.uniform(-np.pi, np.pi))
        out.append(Push(t_s=round(t, 2), dv_mps=(round(float(spec.push_mps * np.cos(a)), 3),
                                                 round(float(spec.push_mps * np.sin(a)), 3), 0.0)))
    return out


def run_walk(scn: Scenario, seed: int, out_dir: Path | None = None, video: bool = False, viewer: bool = False,
             robot_opts: RobotOptions | None = None) -> dict:
    return _run(scn, seed, out_dir, video, path_mode=False, robot_opts=robot_opts)


def run_follow_path(scn: Scenario, seed: int, out_dir: Path | None = None, video: bool = False,
                    viewer: bool = False, robot_opts: RobotOptions | None = None) -> dict:
    return _run(scn, seed, out_dir, video, path_mode=True, robot_opts=robot_opts)


def _run(scn: Scenario, seed: int, out_dir: Path | None, video: bool, path_mode: bool,
         robot_opts: RobotOptions | None = None) -> dict:
    wall0 = time.perf_counter()
    if robot_opts is not None and robot_opts.backend != "sim":
        raise ValueError(f"task {scn.task}: runs on the in-process simulator only (pushes and its metrics need the "
                         f"simulator); over DDS, drive the sim server's loco service (SetVelocity) instead")
    ws = scn.walk_sim
    if scn.random_commands.count > 0 and not path_mode:
        commands, push_list = draw_sequence(scn.random_commands, seed, ws.stand_before_s)
        scn = dataclasses.replace(scn, commands=commands, pushes=push_list)
    scene = generate_scene(scn.scene.kind, scn.scene.params_obj, seed)
    world = build_world(scene)
    sensors = dataclasses.replace(ws.sensors, seed=ws.sensors.seed + seed)  # each run its own noise
    robot = make_robot(world, robot_opts, scn.safety, sim_sensors=sensors)
    ctrl = WalkingController(build_pin_model(), world.joints, ws.control_dt_s, scn.walking)
    limiter = CommandLimiter(ws.control_dt_s, scn.command_limits)
    contacts = ContactMonitor(world)
    slip = _SlipMonitor(world)
    clearance = _clearance_to_obstacles(world) if path_mode else None
    rec = None
    if video and out_dir is not None:
        from ..sim.video import VideoRecorder
        rec = VideoRecorder(world.model, Path(out_dir) / "video.mp4")

    start = scene.robot_start_xy_yaw
    ctrl.reset(robot.read(), start)
    follower = None
    if path_mode:
        pts = np.vstack([np.array(start[:2], float)[None], np.array(scn.path.waypoints, float)])  # from the start pose
        follower = PathFollower(pts, scn.follower, scn.path.final_heading_rad)
        t_end = ws.stand_before_s + scn.path.timeout_s
        schedule = []
    else:
        schedule, t0 = [], ws.stand_before_s
        for c in scn.commands:
            schedule.append((t0, t0 + c.duration_s, np.array([c.vx, c.vy, c.wz])))
            t0 += c.duration_s
        t_end = t0 + ws.stand_after_s
    change_times = [ws.stand_before_s] + [s[1] for s in schedule]
    pushes = sorted(scn.pushes, key=lambda p: p.t_s)
    n_metrics = max(1, int(round(ws.metrics_dt_s / ws.control_dt_s)))
    pel = world.model.body(C.BASE_BODY).id
    log_t, log_v, log_cmd, log_xy, log_est = [], [], [], [], []
    loop_wall = 0.0
    k = 0
    goal_reached_t = None
    while robot.time_s < t_end - 1e-9:
        tl = time.perf_counter()
        t = robot.time_s
        while pushes and t >= pushes[0].t_s:
            robot.data.qvel[0:3] += np.asarray(pushes.pop(0).dv_mps, float)  # disturbance by the simulator
        state = robot.read()
        if path_mode:
            est = ctrl.odometry._last
            if t >= ws.stand_before_s and est is not None:
                R = base_yaw(est.q)
                want = follower.command(est.q[0], est.q[1], R, base_velocity_world(est.q, est.v))
            else:
                want = np.zeros(3)
            if follower.done and goal_reached_t is None:
                goal_reached_t = t
        else:
            want = np.zeros(3)
            for a, b, c in schedule:
                if a <= t < b:
                    want = c
        cmd = limiter.update(want)
        ctrl.set_command(*cmd)
        low = ctrl.step(state, t)
        robot.write(low)
        robot.advance(ws.control_dt_s)
        contacts.update(robot.data)
        if k % n_metrics == 0:
            slip.update(robot.data)
            if clearance is not None:
                clearance.update(robot.data)
            log_t.append(robot.time_s)
            log_v.append([*(rot(_yaw_of(robot.data)).T @ robot.data.qvel[0:2]), robot.data.qvel[5]])  # heading frame
            log_cmd.append(want.copy())
            log_xy.append(robot.data.qpos[0:2].copy())
            e = ctrl.odometry._last
            log_est.append(e.q[0:2].copy() if e is not None else np.zeros(2))
        loop_wall += time.perf_counter() - tl
        if rec is not None:
            rec.maybe_capture(robot.data, robot.data.xpos[pel])
        k += 1
        if contacts.fell:
            break
        if path_mode and goal_reached_t is not None and ctrl.standing and t - goal_reached_t > 1.0:
            break
    if rec is not None:
        rec.close()
    T = np.array(log_t)
    V = np.array(log_v)
    CM = np.array(log_cmd)
    XY = np.array(log_xy)
    window = 2 * scn.walking.gait.step_period_s
    if path_mode:
        vel_rms = yaw_rms = vel_raw = yaw_raw = None
    else:
        vel_rms, vel_raw = _tracking(T, V[:, :2], CM[:, :2], change_times, window)
        yaw_rms, yaw_raw = _tracking(T, V[:, 2:3], CM[:, 2:3], change_times, window)
    dist = float(np.sum(np.linalg.norm(np.diff(XY[::25], axis=0), axis=1))) if len(XY) > 25 else 0.0
    sim_t = robot.time_s
    fell = bool(contacts.fell)
    metrics = {
        "scenario": scn.name,
        "task": scn.task,
        "seed": seed,
        "fell": fell,
        "fall_time_s": contacts.fall_time_s,
        "vel_tracking_rms": None if vel_rms is None else round(vel_rms, 4),
        "yaw_rate_tracking_rms": None if yaw_rms is None else round(yaw_rms, 4),
        "vel_tracking_rms_instant": None if vel_raw is None else round(vel_raw, 4),
        "yaw_rate_tracking_rms_instant": None if yaw_raw is None else round(yaw_raw, 4),
        "distance_m": round(dist, 3),
        "max_tilt_rad": round(contacts.max_tilt_rad, 4),
        "foot_slip_m": round(slip.max_slip, 4),
        "foot_slip_total_m": round(slip.total, 4),
        "odometry_drift_m": round(float(np.linalg.norm(XY[-1] - np.array(log_est[-1]))), 4) if len(XY) else None,
        "steps": ctrl.steps,
        "capture_steps": ctrl.captures,
        "real_time_factor": round(sim_t / max(loop_wall, 1e-9), 3),
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        "sim_time_s": round(sim_t, 3),
        "torque_clamp_steps": robot.clamp_steps,
        "rejected_cmds": robot.rejected_cmds,
        "command_limiter": limiter.counters(),
        "safety": robot.report() if hasattr(robot, "report") else None,
        "final_base_xy_yaw": [float(robot.data.qpos[0]), float(robot.data.qpos[1]), _yaw_of(robot.data)],
    }
    if path_mode:
        goal = np.array(scn.path.waypoints[-1], float)
        gerr = float(np.linalg.norm(robot.data.qpos[0:2] - goal))
        metrics.update({
            "goal_error_m": round(gerr, 4),
            "collisions": contacts.collisions,
            "min_clearance_m": round(clearance.min_clearance_m, 4),
            "goal_reached_time_s": None if goal_reached_t is None else round(goal_reached_t, 3),
            "collision_events": [e.as_dict() for e in contacts.events[:20]],
        })
        metrics["success"] = bool(not fell and gerr <= scn.path.goal_tolerance_m and contacts.collisions == 0)
    else:
        metrics["success"] = bool(not fell and vel_rms is not None and vel_rms <= 0.10
                                  and (yaw_rms is None or yaw_rms <= 0.15))
        metrics["commands"] = [[c.vx, c.vy, c.wz, c.duration_s] for c in scn.commands]
        metrics["pushes"] = [[p.t_s, *p.dv_mps] for p in scn.pushes]
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        np.savez(out / "trace.npz", t=T, v=V, cmd=CM, xy=XY, est_xy=np.array(log_est))
    return metrics


