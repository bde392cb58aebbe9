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

Two longer rungs run only when asked for (``--rungs``), each a fixed set of cases on a process pool:

- ``push_sweep``: walking at 0.3 m/s, one 0.5 m/s push in each of four directions at 9 times spread over 0.9 s (two
  steps) from 4 s: how many of the 36 are survived, and which fell.
- ``fast``: 24 cases above the default 0.5 m/s command limit (forward holds of 0.55-0.7 m/s from standing and after
  slower walking, with a turn or a lateral part, speed changes, 0.3 m/s pushes while walking 0.6 m/s): how many pass
  (no fall, tracking within 0.10 m/s and 0.15 rad/s) and how many fall. Single runs at these speeds are chaotic (a
  parameter's neighbour moves them by more than the parameter does): compare counts, not one case.

``overrides`` (``--set walking.x=...``) apply to every run. Writes ``out_dir/walking_bench.json`` (and each run's
metrics/trace under ``out_dir/runs``).
"""

from __future__ import annotations

import itertools
import json
import platform
import time
from pathlib import Path

import numpy as np

from models.config import apply_overrides

from ..scenario import WalkScenario, scenario_from_dict
from ..tasks.walk import run_walk

RUNGS = ("forward", "lateral", "yaw", "push_standing", "push_walking", "nominal", "push_sweep", "fast")
DEFAULT_RUNGS = RUNGS[:6]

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
PUSH_SWEEP = {"vx": 0.3, "dv": 0.5, "phases": 9, "t0": 4.0, "span_s": 0.9, "walk_s": 6.0, "after_s": 2.0}
FAST_CASES = {  # name: (vx, vy, wz, duration) commands, (t, dvx, dvy) pushes
    **{f"fwd{v:g}{lead}": (lead_cmds + [(v, 0, 0, 10), (0, 0, 0, 2)], [])
       for v in (0.55, 0.6, 0.65)
       for lead, lead_cmds in (("", []), ("_after0.3", [(0.3, 0, 0, 2)]), ("_after0.4", [(0.4, 0, 0, 3)]))},
    "fwd0.7": ([(0.7, 0, 0, 10), (0, 0, 0, 2)], []),
    "0.6turn+": ([(0.6, 0, 0.3, 8), (0, 0, 0, 2)], []),
    "0.6turn-": ([(0.6, 0, -0.3, 8), (0, 0, 0, 2)], []),
    "0.6lat+": ([(0.6, 0.1, 0, 8), (0, 0, 0, 2)], []),
    "0.6lat-": ([(0.6, -0.1, 0, 8), (0, 0, 0, 2)], []),
    "0.6-0.3-0.6": ([(0.6, 0, 0, 5), (0.3, 0, 0, 4), (0.6, 0, -0.3, 4), (0, 0, 0, 2)], []),
    "0.55-0.65": ([(0.55, 0, 0, 5), (0.65, 0, 0, 5), (0, 0, 0, 2)], []),
    **{f"push{t:g}{d}": ([(0.6, 0, 0, 8), (0, 0, 0, 2)], [(t, dx, dy)])
       for t in (5.0, 5.2) for d, dx, dy in (("+x", 0.3, 0), ("-x", -0.3, 0), ("+y", 0, 0.3), ("-y", 0, -0.3))},
}
VEL_OK, YAW_OK = 0.10, 0.15
ACHIEVED_TOL = 0.15  # max_tracked also needs the mean achieved velocity within 15 % of the command


def _scenario(name: str, commands, pushes=(), limits: dict | None = None, stand_after_s: float = 1.5,
              overrides: list[str] | None = None) -> WalkScenario:
    raw = {
        "task": "walk",
        "scene": {"kind": "flat"},
        "commands": [{"vx": c[0], "vy": c[1], "wz": c[2], "duration_s": c[3]} for c in commands],
        "pushes": [{"t_s": t, "dv_mps": [dx, dy, 0.0]} for t, dx, dy in pushes],
        "walk": {"stand_after_s": stand_after_s},
    }
    if limits:
        raw["command_limits"] = limits
    scn = scenario_from_dict(apply_overrides(raw, overrides or []))
    scn.name = name
    return scn


def _run_case(job) -> tuple[str, dict]:
    """One case on a worker process: (name, commands, pushes, limits, stand_after_s, overrides, out_dir)."""
    name, cmds, pushes, limits, after, overrides, out = job
    return name, run_walk(_scenario(name, cmds, pushes, limits, after, overrides), 0, Path(out))


class _Runs:
    def __init__(self, out_dir: Path, overrides: list[str] | None = None, jobs: int = 1):
        self.dir = Path(out_dir) / "runs"
        self.overrides, self.jobs = list(overrides or []), jobs
        self.sim_s = 0.0
        self.loop_s = 0.0
        self.n = 0

    def _count(self, m: dict) -> None:
        self.n += 1
        self.sim_s += m["sim_time_s"]
        self.loop_s += m["sim_time_s"] / max(m["real_time_factor"], 1e-9)

    def run(self, name: str, commands, pushes=(), limits: dict | None = None) -> tuple[dict, dict]:
        out = self.dir / name
        m = run_walk(_scenario(name, commands, pushes, limits, overrides=self.overrides), 0, out)
        self._count(m)
        return m, dict(np.load(out / "trace.npz"))

    def many(self, cases: dict, limits: dict | None = None, stand_after_s: float = 1.5) -> dict[str, dict]:
        """Every case (name: (commands, pushes)) on ``jobs`` processes; their metrics by name."""
        from ..runner import map_jobs

        jobs = [(n, c, p, limits, stand_after_s, self.overrides, str(self.dir / n)) for n, (c, p) in cases.items()]
        res = dict(map_jobs(_run_case, jobs, self.jobs, "bench walking"))
        for m in res.values():
            self._count(m)
        return res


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
        m, tr = runs.run(f"{axis}_{v:g}", [tuple(cmd)], limits=lim)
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
            m, _ = runs.run(name, cmds, [(t_push, dv * dx, dv * dy)])
            results.append({"dir": [dx, dy], "fell": m["fell"], "fall_time_s": m["fall_time_s"],
                            "max_tilt_rad": m["max_tilt_rad"]})
        survived = not any(r["fell"] for r in results)
        rungs.append({"dv_m_s": dv, "survived_all_dirs": survived, "runs": results})
        if not survived:
            break
        best = dv
    return {"unit": "m/s", "walking_vx": walking_vx, "max_survived_all_dirs": best, "rungs": rungs}


def _push_sweep(runs: _Runs) -> dict:
    p = PUSH_SWEEP
    cmds = [(p["vx"], 0.0, 0.0, p["walk_s"]), (0.0, 0.0, 0.0, 1.0)]
    times = [p["t0"] + p["span_s"] * i / p["phases"] for i in range(p["phases"])]
    cases = {f"sweep_{t:.2f}_{dx:+d}{dy:+d}": (cmds, [(t, dx * p["dv"], dy * p["dv"])])
             for t, (dx, dy) in itertools.product(times, [(1, 0), (-1, 0), (0, 1), (0, -1)])}
    res = runs.many(cases, stand_after_s=p["after_s"])
    fell = [n for n, m in res.items() if m["fell"]]
    return {**p, "cases": len(res), "survived": len(res) - len(fell), "fell": sorted(fell)}


def _fast(runs: _Runs) -> dict:
    res = runs.many(FAST_CASES, limits={"max_vx_m_s": 1.0}, stand_after_s=2.0)
    rows = {n: {"fell": m["fell"], "fall_time_s": m["fall_time_s"], "vel_tracking_rms": m["vel_tracking_rms"],
                "yaw_rate_tracking_rms": m["yaw_rate_tracking_rms"], "distance_m": m["distance_m"],
                "pass": bool(not m["fell"] and m["vel_tracking_rms"] <= VEL_OK and m["yaw_rate_tracking_rms"] <= YAW_OK)}
            for n, m in res.items()}
    return {"cases": len(rows), "passed": sum(r["pass"] for r in rows.values()),
            "falls": sum(r["fell"] for r in rows.values()), "runs": rows}


def run_walking_bench(out_dir: Path, quick: bool = False, rungs=DEFAULT_RUNGS, overrides: list[str] | None = None,
                      jobs: int = 1) -> dict:
    """Run the benchmark's ``rungs`` (``quick``: a tiny smoke version of the ladders); writes
    ``out_dir/walking_bench.json``."""
    bad = [r for r in rungs if r not in RUNGS]
    if bad:
        raise ValueError(f"--rungs {bad[0]!r}: allowed {', '.join(RUNGS)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    P = QUICK if quick else FULL
    wall0 = time.perf_counter()
    runs = _Runs(out_dir, overrides, jobs)
    res: dict = {"quick": quick, "overrides": list(overrides or []),
                 "machine": f"{platform.machine()} {platform.processor() or ''}".strip()}
    for axis in ("forward", "lateral", "yaw"):
        if P[axis] and axis in rungs:
            res[axis] = _ladder(runs, axis, P[axis], P["hold_s"])
    if "push_standing" in rungs:
        res["push_standing"] = _push_ladder(runs, P["push"], P["push_dirs"], None)
    if "push_walking" in rungs:
        res["push_walking"] = _push_ladder(runs, P["push"], P["push_dirs"], P["push_walk_vx"])
    if "nominal" in rungs:
        m, _ = runs.run("nominal", P["nominal"])
        res["nominal"] = {"commands": [list(c) for c in P["nominal"]], "fell": m["fell"],
                          "vel_tracking_rms": m["vel_tracking_rms"], "yaw_rate_tracking_rms": m["yaw_rate_tracking_rms"],
                          "vel_tracking_rms_instant": m["vel_tracking_rms_instant"],
                          "yaw_rate_tracking_rms_instant": m["yaw_rate_tracking_rms_instant"],
                          "real_time_factor": m["real_time_factor"], "walker_tick_ms": m["walker_tick_ms"]}
    if "push_sweep" in rungs:
        res["push_sweep"] = _push_sweep(runs)
    if "fast" in rungs:
        res["fast"] = _fast(runs)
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
        tk = n.get("walker_tick_ms")
        if tk:
            lines.append(f"  walker tick (limiter + controller, wall clock, {tk['ticks']} ticks of the nominal run): "
                         f"median {tk['median']} ms, p99 {tk['p99']} ms, max {tk['max']} ms")
    p = res.get("push_sweep")
    if p:
        lines.append(f"  push sweep: {p['dv']} m/s walking {p['vx']} m/s, survived {p['survived']} of {p['cases']}"
                     + (f"; fell: {' '.join(p['fell'])}" if p["fell"] else ""))
    f = res.get("fast")
    if f:
        lines.append(f"  fast (above 0.5 m/s): {f['passed']} of {f['cases']} pass, {f['falls']} fall")
        for name, r in f["runs"].items():
            state = f"fell at {r['fall_time_s']:.1f} s" if r["fell"] else "no fall"
            lines.append(f"    {name:15s} {state:15s} vel {r['vel_tracking_rms']:.3f} yaw "
                         f"{r['yaw_rate_tracking_rms']:.3f} distance {r['distance_m']:.2f} m{'  pass' if r['pass'] else ''}")
    return "\n".join(lines)
