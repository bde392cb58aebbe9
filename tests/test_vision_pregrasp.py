"""Vision pre-grasp: the camera pose the controller computes from its own estimate agrees
with the simulator's camera, and the planner-in-the-loop reach lands near the true pose."""

from __future__ import annotations

import numpy as np
import pytest

from control.estimation import LegOdometry
from control.kinematics import build_pin_model
from g1_stack.robot.mujoco_backend import MujocoRobot
from g1_stack.runner import run_one
from g1_stack.scenario import load_scenario
from g1_stack.sim.scene import TableParams, generate_scene
from g1_stack.sim.world import build_world
from g1_stack.perception.targets import camera_pose
from models.g1 import constants as C
from models.g1.pregrasp import PALM_ABOVE_TABLE_M


def test_camera_pose_from_the_estimate_matches_the_simulator():
    scene = generate_scene("table", TableParams(n_distractors=(0, 0)), 5)
    world = build_world(scene)
    robot = MujocoRobot(world)
    odo = LegOdometry(build_pin_model(), world.joints)
    st = robot.read()
    odo.reset(st, scene.robot_start_xy_yaw)
    est = odo.update(st)
    T = camera_pose(build_world(scene, static_objects=True).model, world.joints, est.q)
    cid = world.model.camera(C.HEAD_CAMERA).id
    np.testing.assert_allclose(T[:3, 3], robot.data.cam_xpos[cid], atol=0.01)
    np.testing.assert_allclose(T[:3, :3], robot.data.cam_xmat[cid].reshape(3, 3), atol=0.01)


def test_vision_pregrasp_closed_loop_reaches_near_the_true_pose():
    m = run_one("scenarios/pregrasp_vision.yaml", 108, None)
    assert m["target_source"] == "vision" and m["vision"]["plan_ms"] > 0
    assert not m["fell"] and m["collisions"] == 0
    assert m["vision"]["depth_refined"], "the default refines the planner's point with the depth stream"
    assert m["target_error_m"] < 0.015, "the depth-refined target is within 1.5 cm of the true pre-grasp pose"
    assert m["hand_pos_error_m"] < 0.03
    # the IK's collision model is the depth stream's table and object, not the scene's (close to it, not it)
    truth = generate_scene("table", load_scenario("scenarios/pregrasp_vision.yaml").scene.params_obj, 108)
    top, obj = m["vision"]["collision_top_z_m"], np.array(m["vision"]["collision_object_world"])
    assert top != truth.item("table0").top_z_m and abs(top - truth.item("table0").top_z_m) < 0.01
    assert 0 < np.linalg.norm(obj[:2] - np.array(truth.item(truth.target).pos[:2])) < 0.02


def test_vision_pregrasp_planner_only_uses_the_planners_point():
    m = run_one("scenarios/pregrasp_vision.yaml", 108, None, ["pregrasp.refine=none"])
    assert not m["vision"]["depth_refined"] and m["vision"]["planner_surface_point_world"] is None
    assert not m["fell"]
    assert m["target_error_m"] < 0.03, "the planner's target is within 3 cm of the true pre-grasp pose"
    # no depth: the collision model's top is the labels' palm height under the planner's point
    assert m["vision"]["collision_top_z_m"] == pytest.approx(m["vision"]["surface_point_world"][2] - PALM_ABOVE_TABLE_M)
