"""Walking benchmark: how far the model-based walker goes, closed loop in MuJoCo.

Every number comes from the ``walk`` task runner (``g1_stack.tasks.walk.run_walk``: the same
controller, safety layer and ground-truth metrics as ``g1-stack run``), on scenarios built
here in code:

- ``forward`` / ``lateral`` / ``yaw``: a ladder of commands, each held for ``hold_s`` (10 s)
  from standing, then stop; the largest held without a fall (the ladder stops at the first
  fall). Each rung also reports the mean achieved velocity over the second half of the hold
  and the tracking RMS, and ``max_tracked`` is the largest rung survived that also tracks within
  0.10 m/s (0.15 rad/s) and whose mean achieved velocity is within 15 % of it: a command that is survived but not followed is not a speed reached.
  The command limiter's velocity limits are raised to the ladder's top so the command
  reaches the controller unclipped (its acceleration/jerk limits stay).
- ``push_standing`` / ``push_walking``: a ladder of instant base-velocity changes (applied by
  the simulator: a disturbance, not support) in four directions (+x, -x, +y, -y), standing, or
  walking at ``push_walk_vx``; a magnitude counts as survived when all four directions are.
- ``nominal``: tracking at the nominal command sequence (forward, lateral, turn, mixed, stop),
  cycle-averaged and instantaneous RMS; ``real_time_factor``: sim time / controller+sim wall
  time over all runs.

Writes ``out_dir/walking_bench.json`` (and each run's metrics/trace under ``out_dir/runs``).
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

from ..scenario import WalkScenario, scenario_from_dict
from .walk import run_walk

FULL = {
    "hold_s": 10.0,
    "forward": [0.2, 0.3, 0.4, 0.5, 0.6, 0.65, 0.7, 0.75, 0.8],
    "lateral": [0.1, 0.15, 0.2, 0.25, 0.3],
    "yaw": [0.3, 0.6, 0.8, 1.0],
    "push": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
    "push_dirs": [(1, 0), (-1, 0), (0, 1), (0, -1)],
    "push_walk_vx": 0.3,
    "nominal": [(0.3, 0.0, 0.0, 6.0), (0.0, 0.2, 0.0, 5.0), (0.0, 0.0, 0.6, 5.0), (0.2, 0.0, 0.3, 5.0),
                (0.0, 0.0, 0.0, 2.0)],
}
QUICK = {
    "hold_s": 2.0,
    "forward": [0.2],
    "lateral": [],
    "yaw": [],
    "push": [0.1],
    "push_dirs": [(1, 0)],
    "push_walk_vx": 0.2,
    "nominal": [(0.2, 0.0, 0.0, 2.0)],
}
VEL_OK, YAW_OK = 0.10, 0.15
ACHIEVED_TOL = 0.15  # max_tracked also needs the mean achieved velocity within 15 % of the command


def _scenario(name: str, commands, pushes=(), limits: dict | None = None, stand_after_s: float = 1.5) -> WalkScenario:
    raw = {
        "task": "walk",
        "scene": {"kind": "flat"},
        "commands": [{"vx": c[0], "vy": c[1], "wz": c[2], "duration_s": c[3]} for c in commands],
        "pushes": [{"t_s": t, "dv_mps": [dx, dy, 0.0]} for t, dx, dy in pushes],
        "walk": {"stand_after_s": stand_after_s},
    }
    if limits:
        raw["command_limits"] = limits
    scn = scenario_from_dict(raw)
    scn.name = name
    return scn


class _Runs:
    def __init__(self, out_dir: Path):
        self.dir = Path(out_dir) / "runs"
        self.sim_s = 0.0
        self.loop_s = 0.0
        self.n = 0

    def run(self, scn: Scenario) -> tuple[dict, dict]:
        out = self.dir / scn.name
        m = run_walk(scn, 0, out)
        self.n += 1
        self.sim_s += m["sim_time_s"]
        self.loop_s += m["sim_time_s"] / max(m["real_time_factor"], 1e-9)
        tr = dict(np.load(out / "trace.npz"))
        return m, tr


def _mean_vel(tr: dict, t0: float, t1: float) -> list[float] | None:
    """The mean planar base velocity (vx, vy, wz; ground truth) over [t0, t1), or None where the run ended before it
    (a fall in the first half of the hold)."""
    t = tr["t"]
    k = (t >= t0) & (t < t1)
    if k.sum() < 2:
        return None
    return [round(float(x), 4) for x in tr["v"][k].mean(axis=0)]


def _rung_text(r: dict) -> str:
    """One ladder rung for the summary: command -> achieved, or where it fell."""
    fell = f" fell at {r['fall_time_s']:.1f} s" if r["fell"] else ""
    got = f"->{r['achieved']:+.2f}" if r["achieved"] is not None else ""
    return f"{r['command']:g}{got}{fell}"


def _ladder(runs: _Runs, axis: str, values, hold_s: float) -> dict:
    idx = {"forward": 0, "lateral": 1, "yaw": 2}[axis]
    lim = {"max_vx_m_s": max(list(values) + [0.5]), "max_vy_m_s": max(list(values) + [0.25]),
           "max_wz_rad_s": max(list(values) + [0.8])}
    rungs, best, tracked = [], None, None
    t_walk = 1.0  # stand_before_s
    for v in values:
        cmd = [0.0, 0.0, 0.0, hold_s]
        cmd[idx] = v
        m, tr = runs.run(_scenario(f"{axis}_{v:g}", [tuple(cmd)], limits=lim))
        mv = _mean_vel(tr, t_walk + 0.5 * hold_s, t_walk + hold_s)
        ok_track = (m["vel_tracking_rms"] is not None and m["vel_tracking_rms"] <= VEL_OK
                    and (m["yaw_rate_tracking_rms"] is None or m["yaw_rate_tracking_rms"] <= YAW_OK)
                    and mv is not None and abs(mv[idx] - v) <= ACHIEVED_TOL * abs(v))
        rungs.append({"command": v, "fell": m["fell"], "fall_time_s": m["fall_time_s"],
                      "mean_velocity_second_half": mv, "achieved": mv[idx] if mv else None,
                      "vel_tracking_rms": m["vel_tracking_rms"], "yaw_rate_tracking_rms": m["yaw_rate_tracking_rms"],
                      "vel_tracking_rms_instant": m["vel_tracking_rms_instant"],
                      "yaw_rate_tracking_rms_instant": m["yaw_rate_tracking_rms_instant"],
                      "foot_slip_m": m["foot_slip_m"], "safety": {k: c for k, c in m["safety"]["counts"].items() if c}})
        if m["fell"]:
            break
        best = v
        if ok_track:
            tracked = v
    unit = "rad/s" if axis == "yaw" else "m/s"
    return {"unit": unit, "hold_s": hold_s, "max_held": best, "max_tracked": tracked, "rungs": rungs}


def _push_ladder(runs: _Runs, values, dirs, walking_vx: float | None) -> dict:
    rungs, best = [], None
    for dv in values:
        results = []
        for dx, dy in dirs:
            if walking_vx is None:
                cmds, t_push, tag = [(0.0, 0.0, 0.0, 3.0)], 2.0, "stand"
            else:
                cmds, t_push, tag = [(walking_vx, 0.0, 0.0, 6.0), (0.0, 0.0, 0.0, 1.0)], 4.0, "walk"
            name = f"push_{tag}_{dv:g}_{dx:+d}{dy:+d}"
            m, _ = runs.run(_scenario(name, cmds, [(t_push, dv * dx, dv * dy)]))
            results.append({"dir": [dx, dy], "fell": m["fell"], "fall_time_s": m["fall_time_s"],
                            "max_tilt_rad": m["max_tilt_rad"]})
        survived = not any(r["fell"] for r in results)
        rungs.append({"dv_m_s": dv, "survived_all_dirs": survived, "runs": results})
        if not survived:
            break
        best = dv
    return {"unit": "m/s", "walking_vx": walking_vx, "max_survived_all_dirs": best, "rungs": rungs}


def run_walking_bench(out_dir: Path, quick: bool = False) -> dict:
    """Run the benchmark (``quick``: a tiny smoke version); writes ``out_dir/walking_bench.json``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    P = QUICK if quick else FULL
    wall0 = time.perf_counter()
    runs = _Runs(out_dir)
    res: dict = {"quick": quick, "machine": f"{platform.machine()} {platform.processor() or ''}".strip()}
    for axis in ("forward", "lateral", "yaw"):
        if P[axis]:
            res[axis] = _ladder(runs, axis, P[axis], P["hold_s"])
    res["push_standing"] = _push_ladder(runs, P["push"], P["push_dirs"], None)
    res["push_walking"] = _push_ladder(runs, P["push"], P["push_dirs"], P["push_walk_vx"])
    m, _ = runs.run(_scenario("nominal", P["nominal"]))
    res["nominal"] = {"commands": [list(c) for c in P["nominal"]], "fell": m["fell"],
                      "vel_tracking_rms": m["vel_tracking_rms"], "yaw_rate_tracking_rms": m["yaw_rate_tracking_rms"],
                      "vel_tracking_rms_instant": m["vel_tracking_rms_instant"],
                      "yaw_rate_tracking_rms_instant": m["yaw_rate_tracking_rms_instant"],
                      "real_time_factor": m["real_time_factor"]}
    res["real_time_factor"] = round(runs.sim_s / max(runs.loop_s, 1e-9), 3)
    res["runs"] = runs.n
    res["sim_time_s"] = round(runs.sim_s, 2)
    res["wall_time_s"] = round(time.perf_counter() - wall0, 1)
    (out_dir / "walking_bench.json").write_text(json.dumps(res, indent=2))
    return res


def format_walking_bench(res: dict) -> str:
    """A short human-readable summary of ``run_walking_bench``'s result."""
    lines = [f"walking bench{' (quick)' if res.get('quick') else ''}: {res.get('runs')} runs, "
             f"{res.get('sim_time_s')} s simulated in {res.get('wall_time_s')} s, real-time factor {res.get('real_time_factor')}"]
    for axis in ("forward", "lateral", "yaw"):
        a = res.get(axis)
        if not a:
            continue
        rr = ", ".join(_rung_text(r) for r in a["rungs"])
        lines.append(f"  {axis:8s} max held {a['max_held']} {a['unit']} (tracked within spec: {a['max_tracked']}) "
                     f"for {a['hold_s']:g} s  [cmd->achieved over the hold's second half: {rr}]")
    for k, label in (("push_standing", "push standing"), ("push_walking", "push walking")):
        p = res.get(k)
        if p:
            extra = f" at vx {p['walking_vx']}" if p["walking_vx"] is not None else ""
            lines.append(f"  {label:14s}{extra}: largest survived in all directions {p['max_survived_all_dirs']} m/s")
    n = res.get("nominal")
    if n:
        lines.append(f"  nominal: fell={n['fell']} vel_rms {n['vel_tracking_rms']} m/s (instant {n['vel_tracking_rms_instant']}), "
                     f"yaw_rms {n['yaw_rate_tracking_rms']} rad/s (instant {n['yaw_rate_tracking_rms_instant']})")
    return "\n".join(lines)
