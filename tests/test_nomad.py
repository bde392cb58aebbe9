"""The NoMaD-style baseline: its heading frame against the camera, its labels against the planner's, a short
training run that plans on the floor with and without a goal image."""

import numpy as np
import pytest
import torch

from planner.data import write_shard
from planner.nomad import (NomadConfig, NomadNet, NomadPolicy, head_camera_K, to_heading, to_world,
                           train_nomad, training_arrays)
from planner.simdata.labels import samples_from_scene


@pytest.fixture(scope="module")
def nav_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("nomad_data")
    write_shard(d / "explore_0000.npz", samples_from_scene("explore", 3, 3) + samples_from_scene("explore", 4, 2))
    write_shard(d / "goal_table_0000.npz", samples_from_scene("goal_table", 3, 3))
    write_shard(d / "pregrasp_0000.npz", samples_from_scene("pregrasp", 3, 2))
    return d


def test_heading_frame_round_trip_and_points_ahead_are_positive_x():
    from g1_stack.sim.views import SceneRenderer
    from planner.simdata.labels import scene_for

    r = SceneRenderer(scene_for("explore", 3))
    try:
        T = r.set_view(0.3, -0.2, 0.7)
    finally:
        r.close()
    ahead = np.array([[0.3 + np.cos(0.7) * 2.0, -0.2 + np.sin(0.7) * 2.0, 0.0]])
    h = to_heading(ahead, T)
    # the heading is the robot's yaw; the origin the camera, a few centimetres ahead of the pelvis
    assert 1.85 < h[0, 0] < 2.0 and abs(h[0, 1]) < 0.02, h
    pts = np.random.default_rng(0).uniform(-3, 3, (8, 3))
    pts[:, 2] = 0
    np.testing.assert_allclose(to_world(to_heading(pts, T), T), pts, atol=1e-12)
    assert head_camera_K()[0, 0] == pytest.approx(0.5 * 64 / np.tan(np.deg2rad(29.0)))


def test_training_arrays_are_the_navigation_views_with_goal_crops(nav_dir):
    from planner.data import load_dir

    a = training_arrays(load_dir(nav_dir))
    assert len(a["wp"]) == 8  # 5 explore + 3 goal_table; pre-grasp is not a NoMaD task
    assert a["has_goal"].sum() == 3 and (a["goal"][~a["has_goal"]] == 0).all()
    assert (a["wp"][:, :, 0] > 0).all()  # the paths lead ahead of the camera
    assert a["goal"][a["has_goal"]].std() > 0


def test_nomad_trains_and_plans_on_the_floor_with_and_without_a_goal(nav_dir, tmp_path):
    meta = train_nomad([nav_dir], tmp_path / "n.pt", steps=30, batch=4, cfg=NomadConfig(), threads=2,
                       val_every_scene=4)
    assert meta["samples"] == 6 and meta["val_samples"] == 2  # scene 4 is held out
    assert np.isfinite(meta["val_history"][-1]["diff"])
    with pytest.raises(ValueError, match="every scene is a validation scene"):
        train_nomad([nav_dir], tmp_path / "x.pt", steps=1, val_every_scene=1)
    pol = NomadPolicy(tmp_path / "n.pt")
    s = samples_from_scene("goal_table", 4, 1)[0]
    p0 = pol.plan(s.rgb, s.T_world_cam, None, seed=0)
    p1 = pol.plan(s.rgb, s.T_world_cam, s.rgb, seed=0)
    assert p0.shape == (8, 3) and (p0[:, 2] == 0).all() and np.isfinite(p0).all()
    assert not np.allclose(p0, p1), "the goal image changes the plan"
    np.testing.assert_array_equal(p0, pol.plan(s.rgb, s.T_world_cam, None, seed=0))


def test_goal_masking_removes_the_goal_tokens_influence():
    net = NomadNet(NomadConfig()).eval()
    obs, g1, g2 = torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 64)
    masked = torch.tensor([True])
    with torch.no_grad():
        np.testing.assert_allclose(net.context(obs, g1, masked), net.context(obs, g2, masked), atol=1e-6)
        assert not torch.allclose(net.context(obs, g1, ~masked), net.context(obs, g2, ~masked))


def test_shipped_nomad_explores_ahead_on_an_untouched_scene():
    """The shipped baseline's exploration waypoints on an evaluation scene (never trained on) lie ahead of the
    camera, on the floor, and within the 3 m its paths were trained on."""
    from planner.nomad import DEFAULT_NOMAD

    pol = NomadPolicy(DEFAULT_NOMAD)
    assert pol.meta["steps"] > 0 and pol.meta["samples"] > 1000
    s = samples_from_scene("explore", 100_003, 1)[0]
    pts = pol.plan(s.rgb, s.T_world_cam, None, seed=0)
    h = to_heading(pts, s.T_world_cam)
    assert (h[:, 0] > -0.1).all() and h[-1, 0] > 0.5 and np.linalg.norm(h, axis=1).max() < 3.5, h


def test_planner_eval_with_the_baselines_and_the_same_planner_rows_without_nomad(tmp_path):
    """``planner eval`` on one untouched scene of the randomised family: the NoMaD rows are there (explore without
    a goal, goal_nav and ref_goal with the target's crop), and the planner's own rows are exactly those of an
    evaluation without the baseline (its reference views are rendered after the planner's)."""
    from planner.nomad import DEFAULT_NOMAD
    from planner.policy import DEFAULT_CHECKPOINT
    from planner.simdata.evaluate import evaluate

    with_n = evaluate(DEFAULT_CHECKPOINT, [7], tmp_path / "a", views=2, with_baselines=True, family="train",
                      nomad_checkpoint=DEFAULT_NOMAD)
    without = evaluate(DEFAULT_CHECKPOINT, [7], tmp_path / "b", views=2, with_baselines=True, family="train")
    assert with_n["nomad"]["explore"]["n"] == with_n["explore"]["n"] >= 1
    assert with_n["nomad"]["goal_nav"]["n"] >= 1 and "collision_rate" in with_n["nomad"]["goal_nav"]
    for task in ("explore", "goal_nav", "ref_goal", "pregrasp", "pregrasp_far"):
        assert with_n[task] == without[task], task
    assert with_n["baselines"] == without["baselines"]
    assert (tmp_path / "a" / "summary.json").is_file()


def test_nomad_in_the_closed_loop_walks_toward_the_object_in_its_reference_image():
    """``nav.planner: nomad``: the shipped baseline drives the walker from the head camera and the reference image
    (its own waypoints, unchecked), toward the goal, touching nothing, on a development seed."""
    from g1_stack.runner import run_one

    m = run_one("scenarios/ref_goal.yaml", 100, None, ["nav.max_duration_s=4.0", "nav.planner=nomad"])
    assert m["planner"] == "nomad" and m["nomad_goal_image"] and m["plans"] >= 25
    assert not m["fell"] and m["collisions"] == 0
    start, goal = np.array(m["start_xy_yaw"][:2]), np.array(m["goal_true_xy"])
    assert m["distance_m"] > 0.3 and m["goal_error_m"] < np.linalg.norm(goal - start) - 0.2


def test_walk_then_reach_refuses_a_navigation_baseline():
    from g1_stack.runner import run_one

    with pytest.raises(ValueError, match="nav.planner must be 'diffusion'"):
        run_one("scenarios/walk_then_reach.yaml", 0, None, ["nav.planner=nomad"])
