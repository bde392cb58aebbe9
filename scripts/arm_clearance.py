"""Diagnostic: the arms' clearance to the hips and thighs while a scenario runs (ground truth, printing only).

Runs ``g1-stack run`` for one scenario/seed with ContactMonitor.update wrapped: every 10th tick it takes
mj_geomDistance (capped at 0.2 m) between each arm's forearm/wrist/hand colliders (elbow link to the hand
box) and the pelvis, hip pitch/roll/yaw and knee links of both legs, and prints per side the minimum after
the first 0.6 s (the arm posture ramps in), its time and pair, the 5th percentile and the fraction of samples
under 1 cm; the series goes to OUT/arm_clearance.npy (t, left min, right min).

usage: python scripts/arm_clearance.py SCENARIO SEED OUT [key=value ...]
  e.g. python scripts/arm_clearance.py scenarios/walk_sequence.yaml 0 /tmp/ws walking.arm_wrist_yaw_rad=0
"""
import json
import sys

import mujoco
import numpy as np

from g1_stack.runner import run_one
from g1_stack.sim import monitors

_update = monitors.ContactMonitor.update
LOG: list[list[float]] = []
S: dict = {}
ARM = ("elbow_link", "wrist_roll_link", "wrist_pitch_link", "wrist_yaw_link")
LEG = ("hip_pitch_link", "hip_roll_link", "hip_yaw_link", "knee_link")


def _setup(mon) -> None:
    m = mon.world.model

    def geoms(body):
        b = m.body(body).id
        return [int(g) for g in mon.world.robot_geoms if m.geom_bodyid[g] == b]

    legs = geoms("pelvis") + [g for s in ("left", "right") for b in LEG for g in geoms(f"{s}_{b}")]
    S["pairs"] = {s: [(a, b) for a in (g for n in ARM for g in geoms(f"{s}_{n}")) for b in legs]
                  for s in ("left", "right")}
    S["fromto"], S["k"] = np.zeros(6), 0
    S["name"] = lambda g: m.geom(g).name or f"{m.body(m.geom_bodyid[g]).name} (geom {g})"


def update(self, data) -> None:
    _update(self, data)
    if "pairs" not in S:
        _setup(self)
    S["k"] += 1
    if S["k"] % 10:
        return
    m = self.world.model
    row = [float(data.time)]
    for s in ("left", "right"):
        best, pair = 0.2, (-1, -1)
        for a, b in S["pairs"][s]:
            if np.linalg.norm(data.geom_xpos[a] - data.geom_xpos[b]) - m.geom_rbound[a] - m.geom_rbound[b] > best:
                continue
            d = mujoco.mj_geomDistance(m, data, a, b, best, S["fromto"])
            if d < best:
                best, pair = d, (a, b)
        row += [best, *pair]
    LOG.append(row)


monitors.ContactMonitor.update = update

if __name__ == "__main__":
    scenario, seed, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    mm = run_one(scenario, seed, out, sys.argv[4:])
    L = np.array(LOG)
    np.save(f"{out}/arm_clearance.npy", L[:, [0, 1, 4]])
    keys = ("success", "fell", "collisions", "vel_tracking_rms", "yaw_rate_tracking_rms")
    n_self = sum(1 for e in mm.get("collision_events", []) if e["kind"] == "self")
    print(json.dumps({k: mm.get(k) for k in keys}), "self-contact events:", n_self)
    L = L[L[:, 0] > 0.6]
    for j, s in ((1, "left"), (4, "right")):
        i = int(np.argmin(L[:, j]))
        a, b = int(L[i, j + 1]), int(L[i, j + 2])
        print(f"{s}: min {L[i, j]:.4f} m at t={L[i, 0]:.2f} s ({S['name'](a)} - {S['name'](b)}); "
              f"5th percentile {np.percentile(L[:, j], 5):.4f} m; under 1 cm {100 * (L[:, j] < 0.01).mean():.1f} % of samples")
