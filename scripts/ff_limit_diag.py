"""Experiment: which motors' commands go over the robot's limits while walking straight at a speed, and when in the
gait (the safety layer clips them; this reads the walker's own command before it does; printing only).

Per motor, from 2.5 s on: the feed-forward torque's peak against the motor's torque limit, the share of ticks over
it and the peak rate of the position target; then the ticks over the limit on the hip and shoulder pitch motors by
phase, the motor's role (swing / stance leg side) and the swing's progress (tenths), and the peak of the filtered
reference acceleration the inverse dynamics is given.

usage: python scripts/ff_limit_diag.py 0.7 [walking.step_adjust_rate_m_s=1.0 ...]
"""
import collections
import sys
from pathlib import Path
from tempfile import mkdtemp

import numpy as np

from control.locomotion import walking as W
from models.config import apply_overrides, from_dict
from g1_stack.scenario import Scenario
from g1_stack.tasks.walk import run_walk
from models.g1 import constants as C

vx = float(sys.argv[1])
raw = {"task": "walk", "scene": {"kind": "flat"}, "commands": [{"vx": vx, "vy": 0, "wz": 0, "duration_s": 8}],
       "pushes": [], "command_limits": {"max_vx_m_s": 1.0}}
scn = from_dict(Scenario, apply_overrides(raw, sys.argv[2:]), "")
scn.name = "ff_limit_diag"
NM = C.NUM_MOTORS
tau_max = np.array([C.JOINTS[i].tau_max_nm for i in range(NM)])
PITCH = {C.JOINTS[i].name: i for i in range(NM) if C.JOINTS[i].name.endswith(("hip_pitch_joint", "shoulder_pitch_joint"))}
over, peak, rate = np.zeros(NM), np.zeros(NM), np.zeros(NM)
acc_peak = np.zeros(NM)
when = collections.Counter()
state = {"n": 0, "q": None}
step = W.WalkingController.step


def step_and_log(self, st, t):
    out = step(self, st, t)
    if 2.5 < t < 9.0:
        tau, q = np.abs(out.motor_cmd.tau[:NM]), out.motor_cmd.q[:NM].copy()
        over[:] += tau > tau_max
        peak[:] = np.maximum(peak, tau / tau_max)
        if state["q"] is not None:
            rate[:] = np.maximum(rate, np.abs(q - state["q"]) / self.dt)
        state["q"] = q
        state["n"] += 1
        acc_peak[:] = np.maximum(acc_peak, np.abs(self.acc_filt))
        ph = self.phase
        for name, j in PITCH.items():
            if tau[j] > tau_max[j]:
                side = "left" if name.startswith("left") else "right"
                role = "ds" if ph.kind != "ss" else ("stance side" if ph.to == side else "swing side")
                when[(name, ph.kind, role, round(self.t_in / max(ph.dur, 1e-9), 1))] += 1
    return out


W.WalkingController.step = step_and_log
m = run_walk(scn, 0, Path(mkdtemp(prefix="ff_limit_diag_")))
print(f"{vx} m/s: fell {m['fell']} (at {m['fall_time_s']}), velocity / yaw-rate RMS {m['vel_tracking_rms']} / "
      f"{m['yaw_rate_tracking_rms']}, safety layer: tau_clipped {m['safety']['counts']['tau_clipped']}, "
      f"rate_limited {m['safety']['counts']['rate_limited']} ticks")
for i in np.argsort(-peak)[:8]:
    print(f"  {C.JOINTS[i].name:28s} limit {tau_max[i]:4.0f} N m  peak feed-forward {peak[i]:.2f} x  over on "
          f"{100 * over[i] / max(state['n'], 1):4.1f}% of ticks  peak target rate {rate[i]:5.1f} rad/s  peak reference "
          f"acceleration {acc_peak[i]:6.0f} rad/s^2")
print("  ticks over the limit by (motor, phase, side, swing progress):")
for k, c in sorted(when.items(), key=lambda kv: -kv[1])[:10]:
    print(f"    {k}: {c}")
