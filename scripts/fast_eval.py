"""Experiment: the walker above the default command limit (0.5 m/s), 24 fixed cases: forward holds of 0.55, 0.6 and
0.65 m/s for 10 s (from standing, after 2 s at 0.3 m/s, after 3 s at 0.4) and 0.7, 0.6 m/s with a turn or a lateral
part either way, two speed changes, and 0.3 m/s pushes in four directions at two times while walking 0.6 m/s.
Prints each case (fall time or tracking RMS) and the pass count (no fall, velocity RMS <= 0.10, yaw-rate RMS <=
0.15). Single runs at these speeds are chaotic (a parameter's neighbour moves them by
more than the parameter does): compare counts, not one case.

usage: python scripts/fast_eval.py [--set walking.base_vel_slew_m_s2=5 ...] [--jobs 2]
"""
import argparse
from multiprocessing import Pool
from pathlib import Path
from tempfile import mkdtemp

from models.config import apply_overrides, from_dict
from g1_stack.scenario import Scenario
from g1_stack.tasks.walk import run_walk

CASES = {  # (vx, vy, wz, duration) commands, (t, dvx, dvy) pushes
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
ap = argparse.ArgumentParser()
ap.add_argument("--set", action="append", default=[])
ap.add_argument("--jobs", type=int, default=2)
a = ap.parse_args()
OUT = Path(mkdtemp(prefix="fast_eval_"))


def one(name):
    cmds, pushes = CASES[name]
    raw = {"task": "walk", "scene": {"kind": "flat"},
           "commands": [{"vx": vx, "vy": vy, "wz": wz, "duration_s": d} for vx, vy, wz, d in cmds],
           "pushes": [{"t_s": t, "dv_mps": [dx, dy, 0.0]} for t, dx, dy in pushes],
           "command_limits": {"max_vx_m_s": 1.0}}
    scn = from_dict(Scenario, apply_overrides(raw, a.set), "")
    scn.name = name
    return name, run_walk(scn, 0, OUT / name)


if __name__ == "__main__":
    with Pool(a.jobs) as pool:
        res = pool.map(one, list(CASES))
    passed = 0
    for name, m in res:
        ok = not m["fell"] and m["vel_tracking_rms"] <= 0.10 and m["yaw_rate_tracking_rms"] <= 0.15
        passed += ok
        state = f"fell at {m['fall_time_s']:.1f} s" if m["fell"] else "no fall"
        print(f"{name:15s} {state:15s} vel {m['vel_tracking_rms']:.3f} yaw {m['yaw_rate_tracking_rms']:.3f} "
              f"distance {m['distance_m']:.2f} m{'  pass' if ok else ''}")
    print(f"{a.set}: {passed} of {len(res)} pass, {sum(m['fell'] for _, m in res)} falls (runs in {OUT})")
