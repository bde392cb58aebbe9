"""``g1-stack bench``: physics step, whole-body IK, ruckig, balance tick and camera render
times, and the reach scenario's real-time factor beside the bare-physics ceiling.

All figures come from one process in one run, so their ratios are meaningful on a shared,
noisy machine; absolute times vary from run to run.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from . import timeit


def run_bench(out_dir: Path, scenario: str = "scenarios/pregrasp_table.yaml", seeds: int = 3) -> dict:
    from control.ik import PreGraspIK
    from control.kinematics import build_pin_model
    from control.reach import ReachController
    from control.smoothing import JointSmoother

    from ..robot.mujoco_backend import MujocoRobot
    from ..scenario import load_scenario
    from ..sim.camera import HeadCamera
    from ..sim.world import build_world, place_robot
    from ..sim.truth import scene_pregrasp_target
    from ..tasks.pregrasp import run_pregrasp

    scn = load_scenario(scenario)
    res: dict = {"scenario": scenario}
    scene = scn.scene.build(0)
    world = build_world(scene)

    # bare physics: mj_step alone, and the robot backend (motor law + mj_step) holding a stand
    robot = MujocoRobot(world)
    ctrl = ReachController(build_pin_model(), world.joints, build_world(scene, static_objects=True).model, [],
                           0.002, scn.ik, scn.balance, scn.smoothing)
    st = robot.read()
    ctrl.reset(st, scene.robot_start_xy_yaw)
    robot.write(ctrl.step(st, 0.0))
    res["mj_step"] = timeit(lambda: mujoco.mj_step(world.model, robot.data), 2000)
    robot.reset()
    res["physics_step_with_motor_law"] = timeit(robot.step, 2000)
    res["bare_physics_real_time_factor"] = 0.002 / (res["physics_step_with_motor_law"]["median_us"] * 1e-6)

    robot.reset()
    st = robot.read()
    ctrl.reset(st, scene.robot_start_xy_yaw)
    res["balance_control_tick"] = timeit(lambda: ctrl.step(robot.read(), 0.0), 1000)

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

    res["ruckig_update_29dof"] = timeit(ruck, 5000)

    cam = HeadCamera(world.model)
    cam.rgb(robot.data)
    res["head_camera_rgb_64"] = timeit(lambda: cam.rgb(robot.data), 100)
    res["head_camera_depth_64"] = timeit(lambda: cam.depth(robot.data), 50)
    cam.close()
    cam_full = HeadCamera(world.model, draw_robot_meshes=True)
    cam_full.rgb(robot.data)
    res["head_camera_rgb_64_with_robot_meshes"] = timeit(lambda: cam_full.rgb(robot.data), 10)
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
