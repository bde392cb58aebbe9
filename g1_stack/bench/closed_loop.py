"""``g1-stack bench closed-loop``: planning rate, control rate and real-time factor of each closed-loop scenario,
beside the bare-physics ceiling of its scene (physics + motor law alone), measured in one run."""

from __future__ import annotations

import json
from pathlib import Path

from . import timeit


CLOSED_LOOP_RUNS = (  # (scenario, seed, overrides): each as a user runs it, shortened where long
    ("scenarios/pregrasp_vision.yaml", 100, []),
    ("scenarios/goal_nav.yaml", 100, ["nav.max_duration_s=8.0"]),
    ("scenarios/explore.yaml", 100, ["nav.max_duration_s=8.0"]),
    ("scenarios/ref_goal.yaml", 100, ["nav.max_duration_s=8.0"]),
    ("scenarios/walk_then_reach.yaml", 1000, []),
    ("scenarios/walk_velocity.yaml", 0, []),
)


def _bare_physics_rtf(scenario: str, seed: int) -> float:
    from ..robot.mujoco_backend import MujocoRobot
    from ..scenario import load_scenario
    from ..sim.world import build_world

    scn = load_scenario(scenario)
    robot = MujocoRobot(build_world(scn.scene.build(seed)))
    return 0.002 / (timeit(robot.step, 1000)["median_us"] * 1e-6)


def run_closed_loop_bench(out_dir: Path) -> dict:
    """Planning rate, control rate and real-time factor of each closed-loop scenario, beside
    the bare-physics ceiling of its scene (physics + motor law alone), measured in one run."""
    from tqdm import tqdm

    from ..runner import run_one

    rows = []
    for scenario, seed, overrides in tqdm(CLOSED_LOOP_RUNS, desc="bench closed-loop", unit="scenario"):
        m = run_one(scenario, seed, None, overrides)
        rtf = m["real_time_factor"]
        loop_wall = m["sim_time_s"] / max(rtf, 1e-9)
        plans = (m.get("plans") or (1 if m.get("vision") else 0)) + m.get("approach_looks", 0)
        bare = _bare_physics_rtf(scenario, seed)
        rows.append({"scenario": Path(scenario).stem, "seed": seed, "overrides": overrides,
                     "sim_time_s": m["sim_time_s"], "real_time_factor": rtf,
                     "control_hz_wall": round(500.0 * rtf, 1),
                     "plans": plans, "plan_hz_wall": round(plans / loop_wall, 2) if plans else 0.0,
                     "plan_ms_mean": m.get("plan_ms_mean") or (m.get("vision") or {}).get("plan_ms"),
                     "bare_physics_rtf": round(bare, 2), "fraction_of_ceiling": round(rtf / bare, 3),
                     "success": m.get("success")})
    res = {"runs": rows}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "closed_loop_bench.json").write_text(json.dumps(res, indent=2))
    return res


def format_closed_loop_bench(res: dict) -> str:
    lines = [f"{'scenario':<18}{'sim s':>7}{'RTF':>7}{'control Hz':>12}{'plans':>7}{'plan Hz':>9}{'plan ms':>9}"
             f"{'bare RTF':>10}{'of ceiling':>11}"]
    for r in res["runs"]:
        pm = f"{r['plan_ms_mean']:.1f}" if r["plan_ms_mean"] else "-"
        lines.append(f"{r['scenario']:<18}{r['sim_time_s']:>7.1f}{r['real_time_factor']:>7.2f}{r['control_hz_wall']:>12.0f}"
                     f"{r['plans']:>7}{r['plan_hz_wall']:>9.1f}{pm:>9}{r['bare_physics_rtf']:>10.1f}"
                     f"{r['fraction_of_ceiling']:>11.3f}")
    return "\n".join(lines)
