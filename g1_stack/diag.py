"""``g1-stack diag walking SCENARIO --seed N --out DIR``: a ``walk`` scenario run as ``g1-stack run`` runs it, with
the walker's own view recorded tick by tick beside the simulator's truth (printing and plots only; the controller
never sees the truth).

Writes, besides the run's ``metrics.json`` and ``trace.npz``:

- ``diag.npz``, per control tick: ``t`` [s], ``phase`` (0 stand, 1 double, 2 single support), ``stance`` (+1 left,
  -1 right, 0 standing), ``cmd`` (vx, vy, wz as limited), ``v_true`` (vx, vy in the heading frame, wz),
  ``com_ref`` / ``com_est`` / ``com_true`` (x, y) [m], ``zmp_ref`` and ``cop`` (the commanded CoP) [m], ``e_xi`` (the
  DCM error) [m], ``base_est`` / ``base_true`` (x, y, yaw), ``tau_ratio`` (the largest |feed-forward torque| / torque
  limit over the motors), ``step_offset`` [m] (the step adjustment's, in single support);
- ``steps.csv``, one row per touchdown: ``t_s``, ``side`` (the foot that landed), ``landing_error_m`` (the step as
  taken, truth, sole centre from the stance sole's, against the step planned), ``step_offset_m``, ``stance_yaw_slip_rad`` (the stance sole's yaw change
  over the single support, truth), ``max_e_xi_m``, ``max_tau_ratio``, ``odometry_error_m`` (estimated minus true base,
  at touchdown), ``v_error_m_s`` (mean true velocity over the step minus the command);
- ``diag.png``: DCM error, commanded CoP against the planned ZMP, velocity against the command, the torque ratio.

The steps table is printed (``--tail S``: only the steps in the last S seconds before a fall).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from control.kinematics import base_yaw
from models.g1 import constants as C

from .scenario import load_scenario
from .tasks.episode import Episode
from .tasks.phases import Walk, Walker
from .tasks.walk import walk_schedule

PHASE_CODE = {"stand": 0, "ds": 1, "ss": 2}
STEP_COLUMNS = ("t_s", "side", "landing_error_m", "step_offset_m", "stance_yaw_slip_rad", "max_e_xi_m",
                "max_tau_ratio", "odometry_error_m", "v_error_m_s")


class RecordingWalk(Walk):
    """The walk phase, recording the walker's diagnostics and the truth every tick and a row per touchdown."""

    def start(self, ep, state, t):
        super().start(ep, state, t)
        m = ep.world.model
        self.tau_max = np.array([C.JOINTS[i].tau_max_nm for i in range(C.NUM_MOTORS)])
        self.sites = {s: m.site(C.FOOT_SITES[s]).id for s in ("left", "right")}
        self.feet = {s: m.body(C.FOOT_BODIES[s]).id for s in ("left", "right")}
        self.ticks: dict[str, list] = {k: [] for k in ("t", "phase", "stance", "cmd", "v_true", "com_ref", "com_est",
                                                        "com_true", "zmp_ref", "cop", "e_xi", "base_est", "base_true",
                                                        "tau_ratio", "step_offset")}
        self.steps: list[dict] = []
        self._swing = None  # the current single support: (phase, start tick, stance yaw at lift-off)

    def command(self, ep, state, t):
        cmd = super().command(ep, state, t)
        ctrl, data, d = self.walker.ctrl, ep.truth.data, self.walker.ctrl.diagnostics
        ph, k = ctrl.phase, self.ticks
        est = ctrl.estimate
        k["t"].append(t)
        k["phase"].append(PHASE_CODE[ph.kind])
        k["stance"].append(0 if ph.kind == "stand" else (1 if d.stance == "left" else -1))
        k["cmd"].append(ctrl.command.copy())
        k["v_true"].append(ep.truth.base_velocity_heading())
        k["com_ref"].append(np.asarray(d.com_ref)[:2].copy())
        k["com_est"].append(np.asarray(d.com)[:2].copy())
        k["com_true"].append(data.subtree_com[1][:2].copy())
        k["zmp_ref"].append(np.asarray(d.zmp_ref).copy())
        k["cop"].append(np.asarray(d.cop).copy())
        k["e_xi"].append(np.asarray(d.e_xi).copy())
        k["base_est"].append([est.q[0], est.q[1], base_yaw(est.q)])
        k["base_true"].append(list(ep.truth.base_xy_yaw()))
        k["tau_ratio"].append(float(np.max(np.abs(cmd.motor_cmd.tau[ep.world.joints.motor]) / self.tau_max)))
        k["step_offset"].append(float(np.linalg.norm(ctrl.stepper.offset)) if ph.kind == "ss" else 0.0)
        self._track_steps(ph, data)
        return cmd

    def _sole_xy(self, data, side: str) -> np.ndarray:
        R = data.site_xmat[self.sites[side]].reshape(3, 3)
        return (data.site_xpos[self.sites[side]] + R @ np.asarray(C.SOLE_CENTER_M))[:2]

    def _foot_yaw(self, data, side: str) -> float:
        w, x, y, z = data.xquat[self.feet[side]]
        return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))

    def _track_steps(self, ph, data) -> None:
        n = len(self.ticks["t"]) - 1
        if ph.kind == "ss" and (self._swing is None or self._swing[0] is not ph):
            self._swing = (ph, n, self._foot_yaw(data, ph.to))
        elif ph.kind != "ss" and self._swing is not None:
            sw, n0, yaw0 = self._swing
            side = "left" if sw.to == "right" else "right"
            k = {key: np.asarray(v[n0:n + 1]) for key, v in self.ticks.items()}
            # the step as taken (truth: sole centre from the stance sole's) against the step planned (odometry)
            taken = self._sole_xy(data, side) - self._sole_xy(data, sw.to)
            planned = sw.swing_to[:2] - sw.feet[sw.to][:2]
            self.steps.append({
                "t_s": round(self.ticks["t"][n], 3), "side": side,
                "landing_error_m": round(float(np.linalg.norm(taken - planned)), 4),
                "step_offset_m": round(float(k["step_offset"].max()), 4),
                "stance_yaw_slip_rad": round(float(np.angle(np.exp(1j * (self._foot_yaw(data, sw.to) - yaw0)))), 4),
                "max_e_xi_m": round(float(np.linalg.norm(k["e_xi"], axis=1).max()), 4),
                "max_tau_ratio": round(float(k["tau_ratio"].max()), 3),
                "odometry_error_m": round(float(np.linalg.norm(k["base_est"][-1, :2] - k["base_true"][-1, :2])), 4),
                "v_error_m_s": round(float(np.linalg.norm(k["v_true"][:, :2].mean(axis=0) - k["cmd"][:, :2].mean(axis=0))), 4),
            })
            self._swing = None


def diag_walking(scenario: str, seed: int, out_dir: Path, overrides: list[str] | None = None) -> dict:
    """Run the walk with the recording phase; write diag.npz, steps.csv, diag.png; returns the run's metrics with
    ``steps`` (the rows)."""
    scn = load_scenario(scenario, overrides)
    if scn.task != "walk":
        raise ValueError(f"diag walking: {scenario} is a {scn.task} scenario; it needs task: walk")
    scn, schedule, t_end = walk_schedule(scn, seed)
    out_dir = Path(out_dir)
    with Episode(scn, seed, out_dir) as ep:
        ep.pushes = list(scn.pushes)
        walk = RecordingWalk(Walker(ep, scn.walking, scn.command_limits), scn.walk.stand_before_s, schedule=schedule)
        ep.run([walk], t_end)
        m = {**ep.common_metrics(), "steps": len(walk.steps), "final_base_xy_yaw": list(ep.truth.base_xy_yaw())}
        ep.write(m)
    ticks = {k: np.asarray(v) for k, v in walk.ticks.items()}
    np.savez(out_dir / "diag.npz", **ticks)
    with open(out_dir / "steps.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=STEP_COLUMNS)
        w.writeheader()
        w.writerows(walk.steps)
    _plot(ticks, m, out_dir / "diag.png")
    return {**m, "step_rows": walk.steps}


def format_steps(rows: list[dict], tail_s: float | None = None, fall_time_s: float | None = None) -> str:
    if tail_s is not None and fall_time_s is not None:
        rows = [r for r in rows if r["t_s"] >= fall_time_s - tail_s]
    lines = ["  ".join(f"{c:>19}" if i else f"{c:>8}" for i, c in enumerate(STEP_COLUMNS))]
    for r in rows:
        lines.append("  ".join(f"{r[c]:>19}" if i else f"{r[c]:>8}" for i, c in enumerate(STEP_COLUMNS)))
    return "\n".join(lines)


def _plot(k: dict, m: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = k["t"]
    fig, ax = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    ax[0].plot(t, k["e_xi"][:, 0], label="along x")
    ax[0].plot(t, k["e_xi"][:, 1], label="along y")
    ax[0].set(ylabel="DCM error [m]", title=f"{m['scenario']} seed {m['seed']}" + (" (fell)" if m["fell"] else ""))
    for i, (axis, a) in enumerate((("x", ax[1]), ("y", ax[1]))):
        a.plot(t, k["zmp_ref"][:, i], lw=0.8, label=f"planned ZMP {axis}")
        a.plot(t, k["cop"][:, i], lw=0.8, ls="--", label=f"commanded CoP {axis}")
    ax[1].set(ylabel="position [m]")
    for i, name in enumerate(("vx", "vy")):
        ax[2].plot(t, k["v_true"][:, i], lw=0.6, label=f"{name} true")
        ax[2].plot(t, k["cmd"][:, i], label=f"{name} command")
    ax[2].plot(t, k["v_true"][:, 2], lw=0.6, label="wz true [rad/s]")
    ax[2].plot(t, k["cmd"][:, 2], label="wz command [rad/s]")
    ax[2].set(ylabel="velocity [m/s]")
    ax[3].plot(t, k["tau_ratio"], lw=0.7)
    ax[3].axhline(1.0, color="r", ls="--", lw=0.8, label="torque limit")
    ax[3].set(xlabel="t [s]", ylabel="max |tau_ff| / limit")
    for a in ax:
        a.legend(fontsize=7, loc="upper right", ncol=4)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
