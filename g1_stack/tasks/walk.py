"""Walking tasks, closed loop: ``walk`` (velocity commands held in order, or drawn from the seed; optional pushes)
and ``follow_path`` (waypoints in the world frame, obstacles in the scene), each one ``Walk`` phase.

The controller sees LowState only; the path follower uses the controller's own odometry. Ground truth is read for
the metrics only:

- ``vel_tracking_rms``: planar base velocity in the (true) heading frame against the command, averaged over one gait
  cycle (``sim.monitors.tracking_rms``); samples within 1 s after a command change are left out.
  ``vel_tracking_rms_instant``: the same with the raw velocity. ``yaw_rate_tracking_rms``: the same for the yaw rate.
- ``foot_slip_m``: the largest horizontal travel of a foot during one floor contact.
- pushes are applied by the simulator as instant base velocity changes (a disturbance, not support).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from control.locomotion.commands import PathFollower

from ..robot.factory import RobotOptions
from ..scenario import FollowPathScenario, Push, WalkCommand, WalkPhaseConfig, WalkScenario
from ..sim.monitors import tracking_rms
from .episode import Episode
from .phases import Walk, Walker

WALK_VEL_LIMIT, WALK_YAW_RATE_LIMIT = 0.10, 0.15  # a walk succeeds within these tracking RMS [m/s, rad/s]


def _sim_only(scn, robot_opts) -> None:
    if robot_opts is not None and robot_opts.backend != "sim":
        raise ValueError(f"task {scn.task}: runs on the in-process simulator only (pushes and its metrics need the "
                         f"simulator); over DDS, drive the sim server's loco service (SetVelocity) instead")


def walk_schedule(scn: WalkScenario, seed: int):
    """(the scenario with its drawn sequence where ``random_commands`` asks for one, the schedule of (t_start, t_end,
    (vx, vy, wz)) in robot time, the episode's end time)."""
    wp = scn.walk
    if scn.random_commands.count > 0:
        commands, pushes = draw_sequence(scn.random_commands, seed, wp.stand_before_s)
        scn = dataclasses.replace(scn, commands=commands, pushes=pushes)
    schedule, t0 = [], wp.stand_before_s
    for c in scn.commands:
        schedule.append((t0, t0 + c.duration_s, np.array([c.vx, c.vy, c.wz])))
        t0 += c.duration_s
    return scn, schedule, t0 + wp.stand_after_s


def run_walk(scn: WalkScenario, seed: int, out_dir: Path | None = None, video: bool = False, viewer: bool = False,
             robot_opts: RobotOptions | None = None, log: bool = False) -> dict:
    """The velocity commands (or the seed's random sequence) and pushes; success: no fall and tracking within
    ``WALK_VEL_LIMIT`` / ``WALK_YAW_RATE_LIMIT``."""
    _sim_only(scn, robot_opts)
    wp = scn.walk
    scn, schedule, t_end = walk_schedule(scn, seed)
    with Episode(scn, seed, out_dir, video, viewer, robot_opts, log=log) as ep:
        ep.pushes = list(scn.pushes)
        walk = Walk(Walker(ep, scn.walking, scn.command_limits), wp.stand_before_s, schedule=schedule)
        ep.run([walk], t_end)
        m = _walk_metrics(ep, walk)
        T, V, CM = (np.array(walk.log[k]) for k in ("t", "v", "cmd"))
        change_times = [wp.stand_before_s] + [s[1] for s in schedule]
        window = 2 * scn.walking.gait.step_period_s
        vel_rms, vel_raw = tracking_rms(T, V[:, :2], CM[:, :2], change_times, window)
        yaw_rms, yaw_raw = tracking_rms(T, V[:, 2:3], CM[:, 2:3], change_times, window)
        m.update({"vel_tracking_rms": round(vel_rms, 4), "yaw_rate_tracking_rms": round(yaw_rms, 4),
                  "vel_tracking_rms_instant": round(vel_raw, 4), "yaw_rate_tracking_rms_instant": round(yaw_raw, 4),
                  "commands": [[c.vx, c.vy, c.wz, c.duration_s] for c in scn.commands],
                  "pushes": [[p.t_s, *p.dv_mps] for p in scn.pushes]})
        m["success"] = bool(not m["fell"] and vel_rms <= WALK_VEL_LIMIT and yaw_rms <= WALK_YAW_RATE_LIMIT)
        _write(ep, walk, m)
    return m


def run_follow_path(scn: FollowPathScenario, seed: int, out_dir: Path | None = None, video: bool = False,
                    viewer: bool = False, robot_opts: RobotOptions | None = None, log: bool = False) -> dict:
    """The waypoints from the start pose; success: no fall, no collision, the goal within ``path.goal_tolerance_m``."""
    _sim_only(scn, robot_opts)
    with Episode(scn, seed, out_dir, video, viewer, robot_opts, log=log) as ep:
        start = ep.start_pose()
        pts = np.vstack([np.array(start[:2], float)[None], np.array(scn.path.waypoints, float)])
        follower = PathFollower(pts, scn.follower, scn.path.final_heading_rad)
        walk = Walk(Walker(ep, scn.walking, scn.command_limits), scn.path.stand_before_s, follower=follower,
                    clearance=ep.obstacle_clearance())
        ep.run([walk], scn.path.stand_before_s + scn.path.timeout_s)
        m = _walk_metrics(ep, walk)
        gerr = float(np.linalg.norm(ep.truth.base_xy() - np.array(scn.path.waypoints[-1], float)))
        m.update({"vel_tracking_rms": None, "yaw_rate_tracking_rms": None, "vel_tracking_rms_instant": None,
                  "yaw_rate_tracking_rms_instant": None, "goal_error_m": round(gerr, 4),
                  "collisions": ep.contacts.collisions, "min_clearance_m": round(walk.clearance.min_clearance_m, 4),
                  "goal_reached_time_s": None if walk.goal_reached_t is None else round(walk.goal_reached_t, 3)})
        m["success"] = bool(not m["fell"] and gerr <= scn.path.goal_tolerance_m and ep.contacts.collisions == 0)
        _write(ep, walk, m)
    return m


def _walk_metrics(ep: Episode, walk: Walk) -> dict:
    XY, EST = np.array(walk.log["xy"]), np.array(walk.log["est_xy"])
    ctrl = walk.walker.ctrl
    return {
        **ep.common_metrics(),
        "distance_m": round(float(np.sum(np.linalg.norm(np.diff(XY[::25], axis=0), axis=1))), 3)
        if len(XY) > 25 else 0.0,
        "foot_slip_m": round(walk.slip.max_slip, 4), "foot_slip_total_m": round(walk.slip.total, 4),
        "odometry_drift_m": round(float(np.linalg.norm(XY[-1] - EST[-1])), 4) if len(XY) else None,
        "steps": ctrl.steps, "capture_steps": ctrl.captures, "command_limiter": walk.walker.limiter.counters(),
        "walker_tick_ms": walk.walker.tick_ms(),
        "final_base_xy_yaw": list(ep.truth.base_xy_yaw()),
    }


def _write(ep: Episode, walk: Walk, m: dict) -> None:
    ep.write(m, {"t": np.array(walk.log["t"]), "v": np.array(walk.log["v"]), "cmd": np.array(walk.log["cmd"]),
                 "xy": np.array(walk.log["xy"]), "est_xy": np.array(walk.log["est_xy"])})


def draw_sequence(spec, seed: int, t0_s: float = WalkPhaseConfig.stand_before_s) -> tuple[list[WalkCommand], list[Push]]:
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
