"""Planner-in-the-loop navigation: the plan check (the paper's check with the plan's own
predictions), a short closed-loop run, and what happens when no plan is usable."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from g1_stack.runner import run_one
from g1_stack.scenario import NavConfig
from g1_stack.tasks.navigate import area_covered_m2
from g1_stack.tasks.phases.navigate import check_plan


def _plan(trav_value: float = 1.0):
    px = np.column_stack([np.linspace(32, 32, 8), np.linspace(60, 30, 8)])
    return SimpleNamespace(waypoints_px=px, traversability=np.full((64, 64), trav_value))


def test_plan_check_rejects_off_floor_untraversable_and_nonfinite():
    cfg = NavConfig()
    on_floor = np.column_stack([np.linspace(0.5, 2.0, 8), np.zeros(8), np.zeros(8)])
    assert check_plan(_plan(), on_floor, cfg) is None
    up = on_floor.copy()
    up[-1, 2] = 0.6  # a waypoint on a table top
    assert "off the floor" in check_plan(_plan(), up, cfg)
    assert "non-traversable" in check_plan(_plan(0.2), on_floor, cfg)
    nan = on_floor.copy()
    nan[3, 0] = np.nan
    assert "non-finite" in check_plan(_plan(), nan, cfg)


def test_goal_nav_closed_loop_walks_toward_the_table():
    m = run_one("scenarios/goal_nav.yaml", 100, None, ["nav.max_duration_s=4.0"])
    assert not m["fell"] and m["collisions"] == 0
    assert m["plans"] >= 25, "about 10 Hz of robot time after the 1 s stand"
    assert m["distance_m"] > 0.3, "it walks where the planner points"
    start = np.array(m["start_xy_yaw"][:2])
    goal = np.array(m["goal_true_xy"])
    assert m["goal_error_m"] < np.linalg.norm(goal - start), "closer to the goal than at the start"


def test_no_usable_plan_stops_and_stands_without_crashing():
    m = run_one("scenarios/goal_nav.yaml", 100, None, ["nav.max_duration_s=3.0", "nav.min_traversability=1.01"])
    assert m["status"] == "stopped_no_plan"
    assert m["plans_rejected"] == m["plans"] > 0
    assert not m["fell"] and m["distance_m"] < 0.15, "the robot stays where it is"


def test_goal_not_visible_is_a_rejected_plan_and_the_robot_stays():
    # an attention peak can never reach 1.01: to the navigator the goal is never in view
    m = run_one("scenarios/goal_nav.yaml", 101, None, ["nav.max_duration_s=2.5", "nav.min_goal_attention=1.01"])
    assert m["status"] == "stopped_no_plan"
    assert m["reject_reasons"].get("goal not visible", 0) == m["plans"] > 0
    assert not m["fell"] and m["distance_m"] < 0.15


def test_ref_goal_closed_loop_walks_toward_the_object_in_the_reference_image():
    m = run_one("scenarios/ref_goal.yaml", 100, None, ["nav.max_duration_s=4.0"])
    assert not m["fell"] and m["collisions"] == 0
    assert m["plans"] >= 25 and m["goal_item"] is not None
    start, goal = np.array(m["start_xy_yaw"][:2]), np.array(m["goal_true_xy"])
    assert m["distance_m"] > 0.3 and m["goal_error_m"] < np.linalg.norm(goal - start) - 0.2


def test_explore_closed_loop_walks_without_touching_the_scene():
    m = run_one("scenarios/explore.yaml", 100, None, ["nav.max_duration_s=4.0"])
    assert not m["fell"] and m["collisions"] == 0
    assert m["plans"] >= 25 and m["distance_m"] > 0.3
    assert m["distance_m"] < 1.5 and not m["success"] and m["status"] == "walked_too_little", \
        "4 s is too short to walk the 1.5 m an exploring run must"
    assert m["area_covered_m2"] > np.pi * 0.5**2 and 0 < m["mean_clearance_m"] <= 1.0


def test_area_covered_is_the_band_around_the_path():
    """Closed forms: a point covers a disc; a straight path of length L a 2 r x L band with two half discs; a path
    that doubles back covers nothing new."""
    r = 0.5
    assert area_covered_m2(np.zeros((1, 2)), r) == pytest.approx(np.pi * r**2, rel=0.03)
    line = np.stack([np.linspace(0.0, 2.0, 300), np.zeros(300)], axis=1)
    assert area_covered_m2(line, r) == pytest.approx(2 * r * 2.0 + np.pi * r**2, rel=0.03)
    assert area_covered_m2(np.concatenate([line, line[::-1]]), r) == area_covered_m2(line, r)
    bent = np.concatenate([line, np.stack([np.full(300, 2.0), np.linspace(0.0, 2.0, 300)], axis=1)])
    # two such bands, less their overlap at the corner: an r x r square and three quarter discs
    assert area_covered_m2(bent, r) == pytest.approx(2 * (4 * r + np.pi * r**2) - r**2 - 0.75 * np.pi * r**2, rel=0.03)


def test_explore_with_no_usable_plan_turns_in_place_to_search():
    m = run_one("scenarios/explore.yaml", 100, None, ["nav.max_duration_s=4.0", "nav.min_traversability=1.01",
                                                      "nav.search_turn_rad_s=0.3"])
    assert m["status"] == "stopped_no_plan" and m["no_plan_stops"] == 1
    assert not m["fell"] and m["collisions"] == 0
    start, end = np.array(m["start_xy_yaw"]), np.array(m["end_xy_yaw"])
    assert np.linalg.norm(end[:2] - start[:2]) < 0.15, "it stays where it is ..."
    turned = abs(np.arctan2(np.sin(end[2] - start[2]), np.cos(end[2] - start[2])))
    assert turned > 0.2, "... and turns to look for a usable plan"
    assert not m["success"], "standing still is not exploring"


class _ProjectingPlanner:
    """A stand-in planner whose plan is a fixed world path on the floor, projected into the
    camera; ``traversable`` decides whether the plan's own traversability passes the check."""

    def __init__(self, navigator_ref, path_world):
        self.ref, self.path, self.traversable = navigator_ref, path_world, True

    def plan(self, rgb, mode, attention=None, seed=0):
        from planner.geometry import project
        from g1_stack.perception.targets import camera_pose

        nav = self.ref[0]
        T = camera_pose(nav.kin_model, nav.joints, self.ref[1].q, nav.kin_data)
        px, depth = project(self.path, T, nav.K)
        trav = np.full((64, 64), 1.0 if self.traversable else 0.0)
        return SimpleNamespace(waypoints_px=px, depths_m=depth, traversability=trav,
                               attention=np.ones((64, 64), np.float32), score=0.0)


def _navigator(policy: str, plan_world, **nav_cfg):
    from control.kinematics import mj_to_pin
    from g1_stack.scenario import NavScenario
    from g1_stack.tasks.phases import VisionNavigator

    m = plan_world.model
    qpos = m.key_qpos[m.key("stand").id].copy()
    q, v = mj_to_pin(plan_world.joints, qpos[:36], np.zeros(m.nv))  # standing still
    est = SimpleNamespace(q=q, v=v)
    scn = NavScenario(task="goal_nav", nav=NavConfig(**{"near_goal_no_plan": policy, "near_goal_m": 1.6, "freeze_m": 0.5,
                                                     "footprint_half_width_m": 0.0, **nav_cfg}))
    cam = SimpleNamespace(rgb=lambda data: np.zeros((64, 64, 3), np.uint8),
                          intrinsics=SimpleNamespace(K=np.array([[57.7, 0, 31.5], [0, 57.7, 31.5], [0, 0, 1.0]])))
    ref = [None, est]
    path = np.column_stack([np.linspace(0.4, 1.2, 8), np.zeros(8), np.zeros(8)])  # goal 1.2 m ahead
    planner = _ProjectingPlanner(ref, path)
    nav = VisionNavigator(scn, "goal_nav", planner, cam, m, plan_world.joints, 0)
    ref[0] = nav
    return nav, planner, est


def test_near_the_goal_with_no_plan_passing_stop_counts_as_arrived(plan_world):
    nav, planner, est = _navigator("stop", plan_world)
    nav.plan_tick(0.0, est, None)
    assert nav.planned_goal is not None and nav.frozen_goal is None, "1.2 m out: beyond freeze_m (0.5)"
    planner.traversable = False
    for k in range(1, 1 + nav.nav.keep_rejects):
        nav.plan_tick(0.1 * k, est, None)
        assert nav.arrived_t is None, "rejections within keep_rejects: the last path is followed"
    nav.plan_tick(1.0, est, None)
    assert nav.arrived_t == 1.0 and nav.frozen_halted
    assert np.linalg.norm(nav.frozen_goal - np.array([1.2, 0.0])) < nav.nav.stop_short_m + 0.05
    assert not nav.planning


def test_near_the_goal_with_no_plan_passing_freeze_walks_to_the_estimate_and_none_waits(plan_world):
    nav, planner, est = _navigator("freeze", plan_world)
    nav.plan_tick(0.0, est, None)
    planner.traversable = False
    for k in range(1, 2 + nav.nav.keep_rejects):
        nav.plan_tick(0.1 * k, est, None)
    assert nav.frozen_goal is not None and nav.arrived_t is None and nav.follower is not None
    assert nav.command(1.0, est)[0] > 0, "walks on toward the frozen goal"
    nav, planner, est = _navigator("none", plan_world)
    nav.plan_tick(0.0, est, None)
    planner.traversable = False
    for k in range(1, 6):
        nav.plan_tick(0.1 * k, est, None)
    assert nav.frozen_goal is None and nav.follower is None and nav.planning, "stands, still planning"



def _room_navigator(seed: int, back_m: float):
    """A goal_nav navigator with the depth stream (nav.goal_refine: depth) on a room scene, the
    robot standing ``back_m`` from the true goal point toward its start, facing the table."""
    import mujoco
    from scipy.spatial.transform import Rotation

    from control.kinematics import mj_to_pin
    from g1_stack.scenario import NavScenario
    from g1_stack.sim.camera import HeadCamera
    from g1_stack.sim.scene import RoomParams, generate_scene
    from g1_stack.sim.world import build_world
    from g1_stack.tasks.navigate import face_a_table, goal_point
    from g1_stack.tasks.phases import VisionNavigator

    scene = generate_scene("room", RoomParams(), seed)
    table = face_a_table(scene, seed)
    start = np.array(scene.robot_start_xy_yaw[:2])
    goal = goal_point(scene, table, start)
    u = (start - goal) / np.linalg.norm(start - goal)
    world = build_world(scene, static_objects=True)
    m = world.model
    data = mujoco.MjData(m)
    data.qpos[:] = m.key_qpos[m.key("stand").id]
    data.qpos[0:2] = goal + back_m * u
    yaw = np.arctan2(table.pos[1] - data.qpos[1], table.pos[0] - data.qpos[0])
    data.qpos[3:7] = Rotation.from_euler("z", yaw).as_quat(scalar_first=True)
    mujoco.mj_forward(m, data)
    q, v = mj_to_pin(world.joints, data.qpos[:36], np.zeros(m.nv))
    est = SimpleNamespace(q=q, v=v)
    scn = NavScenario(task="goal_nav", nav=NavConfig(goal_refine="depth"))
    cam = SimpleNamespace(intrinsics=SimpleNamespace(K=np.eye(3)))
    nav = VisionNavigator(scn, "goal_nav", None, cam, m, world.joints, seed, depth_camera=HeadCamera(m, 128, 128))
    nav.origin_xy = start
    return nav, est, data, goal, u


def test_frozen_goal_is_measured_by_depth_and_walked_to():
    """goal_refine: depth, frozen while plans pass: the goal becomes the depth-measured approach
    point, within 8 cm of the task's goal point from the scene's footprints, though the
    planner's estimate was 0.3 m aside."""
    nav, est, data, goal, u = _room_navigator(3, 0.8)
    nav.planned_goal = goal + 0.3 * np.array([-u[1], u[0]])
    nav._freeze(est.q[0:2].copy(), est, data)
    assert len(nav.goal_measured) == 1 and nav.depth_looks == 1
    assert np.linalg.norm(nav.frozen_goal - goal) < 0.08
    assert nav.follower is not None and np.allclose(nav.follower.goal, nav.frozen_goal)
    facing = np.array([np.cos(nav.follower.goal_yaw), np.sin(nav.follower.goal_yaw)])
    assert facing @ -u > np.cos(0.15), "it ends facing the table (the task's goal lies on its centre's ray)"
    assert nav.planning, "it keeps measuring while it walks"
    nav.depth_cam.close()


def test_frozen_with_no_plan_passing_walks_only_to_a_measured_goal():
    """Frozen near the goal while no plan passes (the footprint check sees the table): with no
    table where the planner's estimate points, the robot stands instead of walking blind."""
    nav, est, data, goal, u = _room_navigator(3, 0.8)
    nav.halted = True
    nav.planned_goal = goal + 2.5 * u  # behind the robot: nothing to measure there
    nav._freeze(est.q[0:2].copy(), est, data)
    assert nav.frozen_halted and nav.depth_looks == 1 and not nav.goal_measured
    assert nav.follower is None and np.allclose(nav.command(0.0, est), 0.0), "stands"
    nav.planned_goal = goal  # the next look finds the table
    nav.plan_tick(0.1, est, data)
    assert len(nav.goal_measured) == 1 and nav.follower is not None
    assert np.linalg.norm(nav.frozen_goal - goal) < 0.08
    nav.depth_cam.close()
