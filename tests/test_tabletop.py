"""Depth refinement of the pre-grasp target: the table top and the object measured from the
head camera's depth stream, checked against the generated scene's true geometry; the noise
model's statistics; the task's pre-grasp rule applied to the measurement."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from g1_stack.scenario import DepthCameraConfig
from g1_stack.sim.camera import HeadCamera
from g1_stack.sim.scene import TableParams, generate_scene
from g1_stack.sim.world import build_world
from g1_stack.sim.truth import scene_pregrasp_target
from g1_stack.perception.tabletop import TableTop, depth_points, measure_tabletop, noisy_depth, refine_with_depth
from models.g1 import constants as C


def _view(seed: int, size: int = 128, shift_x: float = 0.0, n_distractors=(0, 0)):
    """The stand keyframe's head-camera depth of a table scene (the robot ``shift_x`` toward the
    table), and the true camera pose."""
    scene = generate_scene("table", TableParams(n_distractors=n_distractors), seed)
    world = build_world(scene)
    m = world.model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key_qpos[m.key("stand").id]
    d.qpos[0] += shift_x
    mujoco.mj_forward(m, d)
    cam = HeadCamera(m, size, size)
    depth = cam.depth(d)
    K = cam.intrinsics.K
    cam.close()
    cid = m.camera(C.HEAD_CAMERA).id
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = d.cam_xmat[cid].reshape(3, 3), d.cam_xpos[cid]
    return scene, depth, T, K


@pytest.mark.parametrize("seed", [3, 11])
def test_measured_table_and_object_match_the_scene(seed):
    scene, depth, T, K = _view(seed)
    table, obj = scene.item("table0"), scene.item(scene.target)
    hint = np.array(obj.pos) + np.array([0.03, -0.02, 0.05])  # a planner point a few cm off
    m = measure_tabletop(depth_points(noisy_depth(depth, 0.003, 0.02, np.random.default_rng(seed)), T, K), hint, 0.0)
    assert m is not None
    assert m.top_z_m == pytest.approx(table.top_z_m, abs=0.003)
    assert m.edge_fwd_m == pytest.approx(table.pos[0] - table.geoms[0].size[0], abs=0.01)
    assert np.linalg.norm(m.object_center[:2] - np.array(obj.pos[:2])) < 0.012
    assert m.object_half_width_m == pytest.approx(obj.half_extent_xy_m(), abs=0.01)


@pytest.mark.parametrize("seed", [3, 11])
def test_refined_target_is_the_tasks_pregrasp_pose_from_the_measured_geometry(seed):
    """The planner's point 4 cm too low and 2 cm aside: the refined palm target lands within
    1.5 cm of the pose the task defines from the object's true pose."""
    from models.g1.pregrasp import pose_from_surface_point

    scene, depth, T, K = _view(seed)
    truth = scene_pregrasp_target(scene)
    planner_point = truth.p_world + 0.08 * truth.approach_world + np.array([0.0, 0.02, -0.04])
    p, top = refine_with_depth(planner_point, depth, T, K, 0.0, DepthCameraConfig(), 0.075, np.random.default_rng(0))
    assert top is not None
    tgt = pose_from_surface_point(p, T[:3, 3], 0.0, 0.08)
    assert tgt.hand == truth.hand
    assert np.linalg.norm(tgt.p_world - truth.p_world) < 0.015
    assert tgt.p_world[2] == pytest.approx(scene.item("table0").top_z_m + 0.075, abs=0.004)


def test_no_object_near_the_point_keeps_the_planners_point_and_still_finds_the_table():
    scene, depth, T, K = _view(3)
    far = np.array([5.0, 5.0, 0.2])  # a planner point far off, on no surface
    m = measure_tabletop(depth_points(depth, T, K), far, 0.0)
    assert m is not None and not m.has_object
    assert m.top_z_m == pytest.approx(scene.item("table0").top_z_m, abs=0.003), "the top from all points in view"
    assert m.normal_yaw_rad == pytest.approx(0.0, abs=0.05), "the table faces the robot squarely (yaw 0)"
    p, top = refine_with_depth(far, depth, T, K, 0.0, DepthCameraConfig(), 0.075, np.random.default_rng(0))
    assert not top.has_object and np.array_equal(p, far)
    p, top = refine_with_depth(np.full(3, np.nan), depth, T, K, 0.0, DepthCameraConfig(), 0.075, np.random.default_rng(0))
    assert top is None, "an unusable planner point is passed through, not refined"


def test_edge_normal_of_a_turned_table():
    """Seen 0.3 rad turned (the heading off the table's normal), the measured edge normal is the
    table's true yaw (0) to within 2 degrees."""
    _, depth, T, K = _view(11)
    pts = depth_points(depth, T, K)
    m = measure_tabletop(pts, pts[np.argmax(pts[:, 2])], 0.3)
    assert m.normal_yaw_rad == pytest.approx(0.0, abs=0.035)


def test_depth_noise_grows_with_the_square_of_the_distance_and_drops_pixels():
    rng = np.random.default_rng(0)
    z = np.full((200, 200), 2.0)
    n = noisy_depth(z, 0.003, 0.1, rng)
    kept = n > 0
    assert kept.mean() == pytest.approx(0.9, abs=0.01)
    assert np.std(n[kept] - 2.0) == pytest.approx(0.003 * 4.0, rel=0.05)


def test_surface_point_follows_the_pregrasp_rule():
    m = TableTop(0.65, 0.3, np.array([0.5, -0.15, 0.69]), 0.03, 100, 50)
    for heading in (0.0, 0.6):
        left = np.array([-np.sin(heading), np.cos(heading)])
        p = m.surface_point(-1.0, heading, 0.075)
        assert np.allclose(p[:2], m.object_center[:2] - 0.03 * left)
        assert p[2] == pytest.approx(0.65 + 0.075), "small objects: the palm at 7.5 cm over the top"
    tall = TableTop(0.65, 0.3, np.array([0.5, -0.15, 0.75]), 0.03, 100, 50)
    assert tall.surface_point(1.0, 0.0, 0.075)[2] == pytest.approx(0.75), "tall objects: at their centre height"


def test_edge_under_the_view_is_flagged_not_visible():
    """0.08 m back from the stand keyframe's pose the near edge is in view; 0.12 m closer it is
    under the image's bottom rows, and the measurement says so instead of reporting the border
    as the edge (at the keyframe's own pose the edge is right at the border)."""
    for shift, visible in ((-0.08, True), (0.12, False)):
        scene, depth, T, K = _view(3, shift_x=shift)
        table = scene.item("table0")
        pts, rows = depth_points(depth, T, K, with_rows=True)
        m = measure_tabletop(pts, np.array(scene.item(scene.target).pos), 0.0, rows=rows)
        assert m.edge_visible is visible, shift
        edge = table.pos[0] - table.geoms[0].size[0]
        if visible:
            assert m.edge_fwd_m == pytest.approx(edge, abs=0.01)
        else:
            assert m.edge_fwd_m > edge + 0.02, "what it reports is only a far bound"


def _room_view(seed: int, back_m: float):
    """goal_nav's room scene: the robot ``back_m`` from the true goal point toward its start,
    facing the table; the head camera's depth (128 px) and true pose, the start and the goal."""
    from scipy.spatial.transform import Rotation

    from g1_stack.sim.scene import RoomParams
    from g1_stack.tasks.navigate import face_a_table, goal_point

    scene = generate_scene("room", RoomParams(), seed)
    table = face_a_table(scene, seed)
    start = np.array(scene.robot_start_xy_yaw[:2])
    goal = goal_point(scene, table, start)
    u = (start - goal) / np.linalg.norm(start - goal)
    p = goal + back_m * u
    world = build_world(scene, static_objects=True)
    m = world.model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key_qpos[m.key("stand").id]
    d.qpos[0:2] = p
    d.qpos[3:7] = Rotation.from_euler("z", np.arctan2(*(np.array(table.pos[1::-1]) - p[::-1]))).as_quat(scalar_first=True)
    mujoco.mj_forward(m, d)
    cam = HeadCamera(m, 128, 128)
    depth, K = cam.depth(d), cam.intrinsics.K
    cam.close()
    cid = m.camera(C.HEAD_CAMERA).id
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = d.cam_xmat[cid].reshape(3, 3), d.cam_xpos[cid]
    return start, goal, u, depth, T, K


@pytest.mark.parametrize("seed", [2, 3, 7])
def test_navigation_goal_measured_by_depth_matches_the_tasks_goal_point(seed):
    """0.7 m out, the planner's goal 0.3 m aside and 0.1 m short: the depth-measured approach
    point lands within 8 cm of the goal point the task defines from the scene's footprints
    (``goal_point``: 0.45 m clear of them, toward the start)."""
    from planner import GOAL_STANDOFF_M

    from g1_stack.perception.tabletop import table_approach_point

    start, goal, u, depth, T, K = _room_view(seed, 0.7)
    pts = depth_points(noisy_depth(depth, 0.003, 0.02, np.random.default_rng(seed)), T, K)
    hint = goal + 0.3 * np.array([-u[1], u[0]]) - 0.1 * u
    p = table_approach_point(pts, hint, start, GOAL_STANDOFF_M)
    assert p is not None and np.linalg.norm(p - goal) < 0.08
    assert table_approach_point(pts, hint + 2.0 * u, start, GOAL_STANDOFF_M) is None, \
        "a hint with no table beyond it is not refined"


@pytest.mark.parametrize("seed", [0, 2])
def test_every_object_on_a_cluttered_top_is_measured_and_in_the_collision_model(seed):
    """A table with 4-6 objects: the depth measurement around the target finds each of the others once (their
    centres within 1 cm at the median, 3 cm at most: one cut by the image's border is seen in part), and the reach's
    collision model built from it holds the target and all of them."""
    from g1_stack.perception.scene_model import perceived_scene

    scene, depth, T, K = _view(seed, n_distractors=(3, 5))
    objs = scene.of_kind("object")
    assert len(objs) >= 4, "the scene is cluttered"
    tgt = scene.item(scene.target)
    m = measure_tabletop(depth_points(noisy_depth(depth, 0.003, 0.02, np.random.default_rng(seed)), T, K),
                         np.array(tgt.pos) + np.array([0.03, -0.02, 0.05]), 0.0)
    assert np.linalg.norm(m.object_center[:2] - np.array(tgt.pos[:2])) < 0.012
    others = [o for o in objs if o.name != scene.target]
    assert len(m.others) == len(others)
    errs = [min(np.linalg.norm(c[:2] - np.array(o.pos[:2])) for c, _ in m.others) for o in others]
    assert np.median(errs) < 0.01 and max(errs) < 0.03, errs
    sc = perceived_scene(m.surface_point(1.0, 0.0, 0.075), T[:2, 3], 0.0, m)
    model = sc.of_kind("object")
    assert len(model) == len(objs)
    for o in objs:
        assert min(np.linalg.norm(np.array(it.pos[:2]) - np.array(o.pos[:2])) for it in model) < 0.03, o.name
    for it in model:
        assert it.pos[2] - it.half_height_m() == pytest.approx(m.top_z_m), "each standing on the measured top"


def test_one_object_on_the_top_has_no_others():
    scene, depth, T, K = _view(3)
    m = measure_tabletop(depth_points(noisy_depth(depth, 0.003, 0.02, np.random.default_rng(3)), T, K),
                         np.array(scene.item(scene.target).pos), 0.0)
    assert m.has_object and m.others == []


def test_objects_on_top_splits_touching_clusters_only_when_apart():
    """Synthetic points: two 4 cm blobs 3 cm apart are two objects; 1 cm apart (the grid's reach) they are one;
    points beyond the top's outline are nobody's."""
    from g1_stack.perception.tabletop import objects_on_top

    rng = np.random.default_rng(0)
    top_pts = np.column_stack([rng.uniform(0.3, 0.9, 4000), rng.uniform(-0.5, 0.5, 4000), np.full(4000, 0.65)])

    def blob(x, y, n=200):
        return np.column_stack([rng.uniform(x - 0.02, x + 0.02, n), rng.uniform(y - 0.02, y + 0.02, n),
                                rng.uniform(0.67, 0.75, n)])

    apart = objects_on_top(np.vstack([blob(0.5, 0.0), blob(0.5, 0.07)]), top_pts, 0.65, 0.0)
    assert len(apart) == 2
    assert sorted(round(float(c[1]), 2) for c, _ in apart) == [0.0, 0.07]
    assert all(h == pytest.approx(0.02, abs=0.003) for _, h in apart)
    assert len(objects_on_top(np.vstack([blob(0.5, 0.0), blob(0.5, 0.05)]), top_pts, 0.65, 0.0)) == 1
    assert objects_on_top(blob(1.2, 0.0), top_pts, 0.65, 0.0) == [], "beyond the table: a wall, not an object"


def test_object_reached_names_the_object_whose_pregrasp_pose_the_palm_is_at():
    from g1_stack.sim.truth import object_reached

    scene = generate_scene("table", TableParams(n_distractors=(2, 2)), 4)
    objs = scene.of_kind("object")
    assert len(objs) == 3
    for o in objs:
        p = scene_pregrasp_target(scene, "right", object_name=o.name).p_world
        assert object_reached(scene, p, "right") == (o.name, 0.0)
        assert object_reached(scene, p + np.array([0.0, 0.0, 0.02]), "right") == (o.name, pytest.approx(0.02))
