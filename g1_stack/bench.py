"""``g1-stack bench``: physics step, whole-body IK, ruckig, balance tick and camera render
times, and the reach scenario's real-time factor beside the bare-physics ceiling.

All figures come from one process in one run, so their ratios are meaningful on a shared,
noisy machine; absolute times vary from run to run.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import mujoco
import numpy as np


def _timeit(fn, n: int) -> dict:
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        ts[i] = time.perf_counter() - t0
    return {"median_us": float(np.median(ts) * 1e6), "p99_us": float(np.percentile(ts, 99) * 1e6), "n": n}


def run_bench(out_dir: Path, scenario: str = "scenarios/pregrasp_table.yaml", seeds: int = 3) -> dict:
    from control.ik import PreGraspIK
    from control.kinematics import build_pin_model
    from control.reach import ReachController
    from control.smoothing import JointSmoother

    from .robot.mujoco_backend import MujocoRobot
    from .scenario import load_scenario
    from .sim.camera import HeadCamera
    from .sim.scene import generate_scene
    from .sim.world import build_world, place_robot
    from .sim.truth import scene_pregrasp_target
    from .tasks.pregrasp import run_pregrasp

    scn = load_scenario(scenario)
    res: dict = {"scenario": scenario}
    scene = generate_scene(scn.scene.kind, scn.scene.params_obj, 0)
    world = build_world(scene)

    # bare physics: mj_step alone, and the robot backend (motor law + mj_step) holding a stand
    robot = MujocoRobot(world)
    ctrl = ReachController(build_pin_model(), world.joints, build_world(scene, static_objects=True).model, [],
                           0.002, scn.ik, scn.balance, scn.smoothing)
    st = robot.read()
    ctrl.reset(st, scene.robot_start_xy_yaw)
    robot.write(ctrl.step(st, 0.0))
    res["mj_step"] = _timeit(lambda: mujoco.mj_step(world.model, robot.data), 2000)
    robot.reset()
    res["physics_step_with_motor_law"] = _timeit(robot.step, 2000)
    res["bare_physics_real_time_factor"] = 0.002 / (res["physics_step_with_motor_law"]["median_us"] * 1e-6)

    robot.reset()
    st = robot.read()
    ctrl.reset(st, scene.robot_start_xy_yaw)
    res["balance_control_tick"] = _timeit(lambda: ctrl.step(robot.read(), 0.0), 1000)

    # IK: per QP iteration and per whole two-phase solve, over several scenes
    plan = build_world(scene, static_objects=True)
    d = mujoco.MjData(plan.model)
    place_robot(plan, d)
    tgt = scene_pregrasp_target(scene, scn.pregrasp.hand, scn.pregrasp.standoff_m, scn.pregrasp.palm_above_table_m)
    obst = [int(g) for k in ("table", "object") for g in plan.scene_geoms.get(k, [])]
    solves, per_iter = [], []
    for _ in range(3):
        ik = PreGraspIK(plan.model, tgt.hand, scn.ik, obst)
        r = ik.solve(d.qpos.copy(), tgt.p_world, tgt.R_world)
        solves.append(r.solve_time_s)
        per_iter.append(r.per_iter_ms)
    res["ik_solve"] = {"iterations": r.iterations, "solve_ms_median": float(np.median(solves) * 1e3),
                       "per_iteration_ms_median": float(np.median(per_iter)), "solver": scn.ik.solver,
                       "collision_limits": True}
    ik_free = PreGraspIK(plan.model, tgt.hand, scn.ik, None)
    ik_free.limits = ik_free.limits[:3]  # joint, velocity and base-velocity limits only
    ik_free.limits_near = ik_free.limits
    r2 = ik_free.solve(d.qpos.copy(), tgt.p_world, tgt.R_world)
    res["ik_solve_no_collision_limits"] = {"per_iteration_ms": r2.per_iter_ms, "iterations": r2.iterations}

    sm = JointSmoother.for_g1(0.002)
    sm.reset(np.zeros(29))
    rng = np.random.default_rng(0)
    targets = rng.uniform(-0.5, 0.5, (5000, 29))
    k = iter(range(10**9))

    def ruck():
        i = next(k)
        if i % 50 == 0:
            sm.set_target(targets[i % 5000])
        sm.update()

    res["ruckig_update_29dof"] = _timeit(ruck, 5000)

    cam = HeadCamera(world.model)
    cam.rgb(robot.data)
    res["head_camera_rgb_64"] = _timeit(lambda: cam.rgb(robot.data), 100)
    res["head_camera_depth_64"] = _timeit(lambda: cam.depth(robot.data), 50)
    cam.close()
    cam_full = HeadCamera(world.model, draw_robot_meshes=True)
    cam_full.rgb(robot.data)
    res["head_camera_rgb_64_with_robot_meshes"] = _timeit(lambda: cam_full.rgb(robot.data), 10)
    cam_full.close()

    rtf = []
    for s in range(seeds):
        m = run_pregrasp(scn, s)
        rtf.append(m["real_time_factor"])
    res["reach_scenario_real_time_factor"] = {"median": float(np.median(rtf)), "per_seed": rtf}
    res["reach_rtf_over_bare_physics_rtf"] = float(np.median(rtf) / res["bare_physics_real_time_factor"])
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "bench.json").write_text(json.dumps(res, indent=2))
    return res


def format_bench(res: dict) -> str:
    f = lambda k: f"{res[k]['median_us']:.1f} us (p99 {res[k]['p99_us']:.1f})"  # noqa: E731
    return "\n".join([
        f"mj_step                          {f('mj_step')}",
        f"physics step + motor law         {f('physics_step_with_motor_law')}",
        f"balance control tick (500 Hz)    {f('balance_control_tick')}",
        f"IK QP iteration ({res['ik_solve']['solver']}, collisions) {res['ik_solve']['per_iteration_ms_median']:.3f} ms; "
        f"whole solve {res['ik_solve']['solve_ms_median']:.1f} ms over {res['ik_solve']['iterations']} iterations",
        f"IK QP iteration, no collision limits {res['ik_solve_no_collision_limits']['per_iteration_ms']:.3f} ms",
        f"ruckig update (29 DoF)           {f('ruckig_update_29dof')}",
        f"head camera RGB 64x64            {f('head_camera_rgb_64')}",
        f"head camera depth 64x64          {f('head_camera_depth_64')}",
        f"head camera RGB, robot meshes    {f('head_camera_rgb_64_with_robot_meshes')}",
        f"bare-physics real-time factor    {res['bare_physics_real_time_factor']:.1f}x",
        f"reach scenario real-time factor  {res['reach_scenario_real_time_factor']['median']:.2f}x "
        f"({res['reach_rtf_over_bare_physics_rtf']:.3f} of the bare-physics ceiling)",
    ])


CLOSED_LOOP_RUNS = (  # (scenario, seed, overrides): each as a user runs it, shortened where long
    ("scenarios/pregrasp_vision.yaml", 100, []),
    ("scenarios/goal_nav.yaml", 100, ["nav.max_duration_s=8.0"]),
    ("scenarios/explore.yaml", 100, ["nav.max_duration_s=8.0"]),
    ("scenarios/ref_goal.yaml", 100, ["nav.max_duration_s=8.0"]),
    ("scenarios/walk_then_reach.yaml", 1000, []),
    ("scenarios/walk_velocity.yaml", 0, []),
)


def _bare_physics_rtf(scenario: str, seed: int) -> float:
    from .robot.mujoco_backend import MujocoRobot
    from .scenario import load_scenario
    from .sim.scene import generate_scene
    from .sim.world import build_world

    scn = load_scenario(scenario)
    robot = MujocoRobot(build_world(generate_scene(scn.scene.kind, scn.scene.params_obj, seed)))
    return 0.002 / (_timeit(robot.step, 1000)["median_us"] * 1e-6)


def run_closed_loop_bench(out_dir: Path) -> dict:
    """Planning rate, control rate and real-time factor of each closed-loop scenario, beside
    the bare-physics ceiling of its scene (physics + motor law alone), measured in one run."""
    from tqdm import tqdm

    from .runner import run_one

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
