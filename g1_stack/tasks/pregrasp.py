"""Pre-grasp reach: the G1 stands before a table and brings a palm to the pre-grasp pose
beside the target object, closed loop in MuJoCo.

The target object's true pose gives the pre-grasp pose (the vision planner replaces this
later). Timeline: stand (balance only) -> plan the whole-body IK path -> execute it through
ruckig -> hold until the palm is still -> measure with simulator ground truth.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from control.ik.whole_body import rotation_error_rad
from control.kinematics import build_pin_model
from control.reach import ReachController
from models.g1 import constants as C
from models.g1.pregrasp import PreGraspTarget, pose_from_surface_point

from ..robot.factory import RobotOptions, make_robot
from ..scenario import PregraspConfig, Scenario
from ..sim.monitors import ClearanceMonitor, ContactMonitor
from ..sim.scene import generate_scene
from ..sim.truth import scene_pregrasp_target
from ..sim.world import build_world


def run_pregrasp(scn: Scenario, seed: int, out_dir: Path | None = None, video: bool = False,
                 viewer: bool = False, robot_opts: RobotOptions | None = None) -> dict:
    """One closed-loop pre-grasp episode. Returns the metrics dict (also written to out_dir)."""
    wall0 = time.perf_counter()
    scene = generate_scene(scn.scene.kind, scn.scene.params_obj, seed)
    world = build_world(scene)
    plan_world = build_world(scene, static_objects=True)
    obstacles = [int(g) for k in ("table", "object") for g in plan_world.scene_geoms.get(k, [])]
    robot = make_robot(world, robot_opts, scn.safety)
    target = truth_target = scene_pregrasp_target(scene, scn.pregrasp.hand, scn.pregrasp.standoff_m,
                                                          scn.pregrasp.palm_above_table_m)  # the truth: what success is measured against
    vision = scn.pregrasp.target == "vision"
    vision_info = None
    if vision:
        from planner.policy import DiffusionPlanner

        from ..sim.camera import HeadCamera
        planner = DiffusionPlanner(threads=1)  # beside the controller, one thread (see navigate.py)
        camera = HeadCamera(world.model)
    ctrl = ReachController(build_pin_model(), world.joints, plan_world.model, obstacles, scn.sim.control_dt_s,
                           scn.ik, scn.balance, scn.smoothing)
    contacts = ContactMonitor(world)
    clearance = ClearanceMonitor(world)
    rec = None
    if video and out_dir is not None:
        from ..sim.video import VideoRecorder
        rec = VideoRecorder(world.model, Path(out_dir) / "video.mp4")
    view = _open_viewer(world.model, robot.data) if viewer else None

    state = robot.read()
    # a robot over DDS says where it is (its odometry); the simulator starts at the scene's pose
    start = robot.start_xy_yaw(scene.robot_start_xy_yaw) if hasattr(robot, "start_xy_yaw") else scene.robot_start_xy_yaw
    ctrl.reset(state, start)
    wall_clock = (robot_opts or RobotOptions()).backend != "sim"
    pool = ThreadPoolExecutor(max_workers=1) if wall_clock else None
    switch = sys.getswitchinterval()
    if wall_clock:  # the 500 Hz loop must get the GIL back within a tick while the IK thread plans
        sys.setswitchinterval(0.0005)
    planning = None
    n_metrics = max(1, int(round(scn.sim.metrics_dt_s / scn.sim.control_dt_s)))
    ik_res = None
    settle_time = None
    trace = []
    loop_wall = 0.0
    k = 0
    while robot.time_s < scn.sim.max_duration_s - 1e-9:
        t_loop = time.perf_counter()
        state = robot.read()
        t = robot.time_s
        if vision and vision_info is None and t >= scn.sim.stand_before_s:
            target, vision_info = _look(planner, camera, robot.data, ctrl, plan_world, world, scn, seed)
        if ik_res is None and t >= scn.sim.stand_before_s:
            if not wall_clock:  # simulated time waits for the planner: plan in line, deterministic
                ik_res = ctrl.plan_reach(target.p_world, target.R_world, target.hand, t)
            elif planning is None:  # a real-time robot must keep getting commands while the IK plans
                planning = pool.submit(ctrl.solve_reach, target.p_world, target.R_world, target.hand)
            elif planning.done():
                plan = planning.result()
                ctrl.start_path(plan, t)
                ik_res = plan[0]
        cmd = ctrl.step(state, t)
        robot.write(cmd)
        robot.advance(scn.sim.control_dt_s)
        truth = robot.data  # simulator ground truth, for metrics only; None on a real robot
        if truth is not None:
            contacts.update(truth)
        if k % n_metrics == 0:
            palm = _palm_truth(world.model, truth, target.hand) if truth is not None else ctrl.palm_estimate(target.hand)
            if truth is not None:
                clearance.update(truth)
            trace.append((t, *palm[0], *ctrl.last_balance.cop_world, *ctrl.last_balance.dcm_world))
        loop_wall += time.perf_counter() - t_loop
        if rec is not None and truth is not None:
            rec.maybe_capture(truth, truth.xpos[world.model.body("pelvis").id] + np.array([0.15, 0, -0.15]))
        if view is not None:
            view.sync()
        k += 1
        if contacts.fell:
            break
        if ik_res is not None and ctrl.settled(t, target.hand, scn.sim.settle_speed_m_s, scn.sim.settle_hold_s):
            settle_time = t
            break
    if pool is not None:
        pool.shutdown(wait=True)
        sys.setswitchinterval(switch)
    if rec is not None:
        rec.close()
    if view is not None:
        view.close()

    truth = robot.data
    has_truth = truth is not None
    p_palm, R_palm = (_palm_truth(world.model, truth, target.hand) if has_truth
                      else ctrl.palm_estimate(target.hand)[:2])
    pos_err = float(np.linalg.norm(p_palm - truth_target.p_world))
    ori_err = rotation_error_rad(truth_target.R_world, R_palm)
    if target.hand != truth_target.hand:
        ori_err = float(np.pi)  # the wrong hand: not the pre-grasp pose
    fell = bool(contacts.fell)
    sim_t = robot.time_s
    success = (pos_err <= scn.success.pos_tol_m and ori_err <= scn.success.ori_tol_rad and contacts.collisions == 0
               and not fell)
    hand_body = C.HAND_BODIES[target.hand]
    metrics = {
        "scenario": scn.name,
        "task": scn.task,
        "seed": seed,
        "success": bool(success),
        "fell": fell,
        "collisions": contacts.collisions,
        "min_clearance_m": round(clearance.min_clearance_m, 5),
        "hand_pos_error_m": round(pos_err, 5),
        "hand_ori_error_rad": round(ori_err, 5),
        "real_time_factor": round(sim_t / max(loop_wall, 1e-9), 3),
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        "sim_time_s": round(sim_t, 3),
        "settled": settle_time is not None,
        "settle_time_s": None if settle_time is None else round(settle_time, 3),
        "hand": target.hand,
        "ik_reachable": bool(ik_res.reachable) if ik_res else False,
        "ik_reason": ik_res.reason if ik_res else "not_planned",
        "ik_iterations": ik_res.iterations if ik_res else 0,
        "ik_ms_per_iter": round(ik_res.per_iter_ms, 4) if ik_res else None,
        "ik_pos_error_m": round(ik_res.pos_error_m, 5) if ik_res else None,
        "max_tilt_rad": round(contacts.max_tilt_rad, 4),
        "rejected_cmds": robot.rejected_cmds,
        "torque_clamp_steps": robot.clamp_steps,
        "robot_backend": (robot_opts or RobotOptions()).backend,
        "safety": robot.report() if hasattr(robot, "report") else None,
        "smoother_errors": ctrl.smoother.errors,
        "collision_events": [e.as_dict() for e in contacts.events[:20]],
        "ground_truth": has_truth,  # False: errors are the controller's own estimates (a real robot)
        "final_qpos": [float(x) for x in truth.qpos[:36]] if has_truth else None,
        "hand_frame": {"body": hand_body, "site": C.PALM_SITES[target.hand],
                       "pos_in_body_m": list(C.PALM_POS_IN_HAND_M[target.hand]),
                       "quat_in_body_wxyz": list(C.PALM_QUAT_IN_HAND_WXYZ[target.hand])},
        "target_source": scn.pregrasp.target,
        "target_hand_pos_world_m": [float(x) for x in truth_target.p_world],
        "target_hand_rot_world": [[float(x) for x in row] for row in truth_target.R_world],
        "commanded_hand_pos_world_m": [float(x) for x in target.p_world],
        "target_error_m": round(float(np.linalg.norm(target.p_world - truth_target.p_world)), 5),
        "vision": vision_info.__dict__ if vision_info is not None else None,
        "target_object": {"name": scene.target, "shape": scene.item(scene.target).geoms[0].shape,
                          "pos_world_m": list(scene.item(scene.target).pos)},
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        np.save(out / "trace.npy", np.array(trace))
        if video:
            _plot_trace(np.array(trace), target, out / "reach.png")
    return metrics


def _look(planner, camera, data, ctrl, plan_world, world, scn, seed):
    """Render the head camera, plan, lift with the estimated camera pose: the commanded target."""
    from control.kinematics import base_yaw

    from ..perception.targets import camera_pose, vision_pregrasp_target

    rgb = camera.rgb(data)  # the robot's camera image (the simulator renders what the sensor sees)
    q = ctrl.estimate.q
    T = camera_pose(plan_world.model, world.joints, q)
    target, info = vision_pregrasp_target(planner, rgb, T, camera.intrinsics.K, base_yaw(q), scn.pregrasp.standoff_m,
                                          seed, scn.pregrasp.looks)
    if scn.pregrasp.refine == "depth":  # the head camera's depth stream measures the table and the object
        from ..sim.camera import HeadCamera
        from ..perception.tabletop import refine_with_depth

        cfg = scn.pregrasp.depth
        depth_cam = HeadCamera(world.model, cfg.size_px, cfg.size_px)
        try:
            p, top = refine_with_depth(np.array(info.surface_point_world), depth_cam.depth(data), T,
                                       depth_cam.intrinsics.K, base_yaw(q), cfg, scn.pregrasp.palm_above_table_m,
                                       np.random.default_rng(seed + 7_000_000))
        finally:
            depth_cam.close()
        info.depth_refined = top is not None and top.has_object
        info.planner_surface_point_world = info.surface_point_world
        info.surface_point_world = [float(x) for x in p]
        target = pose_from_surface_point(p, T[:3, 3], base_yaw(q), scn.pregrasp.standoff_m)
    return target, info


def _palm_truth(model: mujoco.MjModel, data: mujoco.MjData, hand: str):
    sid = model.site(C.PALM_SITES[hand]).id
    return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy()


def _open_viewer(model, data):
    try:
        import mujoco.viewer
        return mujoco.viewer.launch_passive(model, data)
    except Exception as e:  # no display, no GLFW
        raise RuntimeError(f"--viewer needs a display (DISPLAY set, GLFW working): {e}") from None


def _plot_trace(trace: np.ndarray, target: PreGraspTarget, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if len(trace) == 0:
        return
    t = trace[:, 0]
    err = np.linalg.norm(trace[:, 1:4] - target.p_world, axis=1)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ax[0].plot(t, 100 * err)
    ax[0].axhline(2.0, color="r", ls="--", lw=0.8, label="2 cm success")
    ax[0].set(xlabel="t [s]", ylabel="palm error [cm]", title="palm to pre-grasp target", yscale="log")
    ax[0].legend()
    ax[1].plot(t, trace[:, 4], label="CoP x")
    ax[1].plot(t, trace[:, 6], label="DCM x")
    ax[1].plot(t, trace[:, 5], label="CoP y")
    ax[1].plot(t, trace[:, 7], label="DCM y")
    ax[1].set(xlabel="t [s]", ylabel="[m]", title="balance: commanded CoP and measured DCM")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
