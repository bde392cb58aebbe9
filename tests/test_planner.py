"""The planner: labels against scene geometry, FiLM, lifting, a tiny overfit, the shipped checkpoint."""


from pathlib import Path

import numpy as np
import pytest
import torch

from planner import K_WAYPOINTS, TASKS
from planner.data import write_shard
from planner.simdata.labels import ROBOT_RADIUS_M, samples_from_scene, scene_for
from planner.geometry import Occupancy, lift, project
from planner.model import PlannerConfig, PlannerNet, SpatialFiLM
from planner.policy import DEFAULT_CHECKPOINT, DiffusionPlanner

K = np.array([[57.73, 0.0, 31.5], [0.0, 57.73, 31.5], [0.0, 0.0, 1.0]])


def _all_pixels():
    v, u = np.mgrid[0:64, 0:64]
    return np.stack([u.ravel(), v.ravel()], 1).astype(float)


@pytest.fixture(scope="module")
def explore_samples():
    return samples_from_scene("explore", 3, 3)


@pytest.fixture(scope="module")
def pregrasp_samples():
    return samples_from_scene("pregrasp", 3, 3)


def test_traversability_is_the_floor_plane(explore_samples):
    """Independent check: traversable pixels lifted with their metric depth lie on z = 0."""
    s = explore_samples[0]
    px = _all_pixels()
    pts = lift(px, s.depth.astype(float).ravel(), s.T_world_cam, K)
    trav = s.trav.ravel().astype(bool)
    assert trav.sum() > 500
    assert np.mean(np.abs(pts[trav, 2]) < 0.02) > 0.97
    assert np.mean(np.abs(pts[~trav, 2]) < 0.02) < 0.2  # little floor is left unlabelled


def test_pregrasp_attention_is_the_target_object(pregrasp_samples):
    s = pregrasp_samples[0]
    scene = scene_for("pregrasp", 3)
    obj = scene.item(scene.target)
    att = s.attn.ravel().astype(bool)
    pts = lift(_all_pixels()[att], s.depth.astype(float).ravel()[att], s.T_world_cam, K)
    r = obj.half_extent_xy_m() + 0.01
    assert att.sum() >= 4
    assert np.all(np.abs(pts[:, :2] - np.array(obj.pos[:2])) <= r + 0.02)
    assert np.all(np.abs(pts[:, 2] - obj.pos[2]) <= obj.half_height_m() + 0.02)


def test_ground_truth_paths_are_on_the_floor_and_clear(explore_samples):
    occ = Occupancy(scene_for("explore", 3))
    for s in explore_samples:
        wp = lift(s.traj_px[:K_WAYPOINTS], s.wp_depth, s.T_world_cam, K)
        assert np.all(np.abs(wp[:, 2]) < 1e-3)
        assert np.all(occ.clearance(wp[:, :2]) >= ROBOT_RADIUS_M - occ.res)
        np.testing.assert_allclose(s.traj_px[K_WAYPOINTS], s.traj_px[0])  # start channel
        np.testing.assert_allclose(s.traj_px[K_WAYPOINTS + 1], s.traj_px[K_WAYPOINTS - 1])  # goal channel


def test_samples_are_deterministic_by_seed():
    a, b = samples_from_scene("goal_nav", 5, 2), samples_from_scene("goal_nav", 5, 2)
    assert len(a) == len(b) > 0
    np.testing.assert_array_equal(a[0].rgb, b[0].rgb)
    np.testing.assert_array_equal(a[0].traj_px, b[0].traj_px)


def test_lift_and_project_round_trip():
    rng = np.random.default_rng(0)
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0] * np.array([1, 1, 1])
    if np.linalg.det(T[:3, :3]) < 0:
        T[:3, 0] *= -1
    T[:3, 3] = rng.normal(size=3)
    px = rng.uniform(0, 63, (50, 2))
    d = rng.uniform(0.3, 5.0, 50)
    px2, d2 = project(lift(px, d, T, K), T, K)
    np.testing.assert_allclose(px2, px, atol=1e-9)
    np.testing.assert_allclose(d2, d, atol=1e-9)


def test_spatial_film_shapes_and_identity_cases():
    film = SpatialFiLM(cond_dim=12, channels=8)
    f = torch.randn(2, 8, 16, 16)
    c = torch.randn(2, 12)
    A = torch.rand(2, 1, 64, 64)
    assert film(f, c, A).shape == f.shape
    torch.testing.assert_close(film(f, c, torch.zeros_like(A)), f)  # at init, no attention: identity
    with torch.no_grad():
        film.gamma.weight.normal_()
        film.beta.weight.normal_()
    g = 1.0 + film.gamma(c)[:, :, None, None]
    torch.testing.assert_close(film(f, c, torch.zeros_like(A)), g * f)  # zero mask: global FiLM
    assert not torch.allclose(film(f, c, A), g * f)  # a mask changes it, spatially


def test_scale_weights_initialised_as_in_the_paper():
    W = PlannerNet(PlannerConfig()).scale_weights.detach()
    assert W[TASKS.index("pregrasp")].tolist() == [1.0, 1.0, 0.5, 0.5]
    assert W[TASKS.index("explore")].tolist() == [0.5, 0.5, 1.0, 1.0]


@pytest.mark.slow
def test_goal_table_views_target_the_nearest_visible_table():
    """Autonomous goal-navigation labels: the attention is the nearest visible table's pixels
    (lifted with their depth, inside that table's footprint), the goal 0.45 m in front of it."""
    from planner import GOAL_STANDOFF_M

    scene = scene_for("goal_nav", 5)
    tables = [it for it in scene.items if it.kind == "table"]
    samples = samples_from_scene("goal_table", 5, 3)
    assert samples and all(s.target_item.startswith("table") for s in samples)
    occ = Occupancy(scene)
    for s in samples:
        att = s.attn.ravel().astype(bool)
        pts = lift(_all_pixels()[att], s.depth.astype(float).ravel()[att], s.T_world_cam, K)
        table = scene.item(s.target_item)
        cam = s.T_world_cam[:3, 3]
        seen = [t for t in tables if np.any(np.linalg.norm(pts[:, :2] - np.array(t.pos[:2]), axis=1) < 0.6)]
        assert table in seen and table == min(seen, key=lambda t: np.hypot(t.pos[0] - cam[0], t.pos[1] - cam[1]))
        assert np.mean(np.linalg.norm(pts[:, :2] - np.array(table.pos[:2]), axis=1) < 0.62) > 0.95
        assert occ.clearance(s.goal_world[None, :2])[0] == pytest.approx(GOAL_STANDOFF_M, abs=0.06)


def test_given_attention_samples_train_the_planner_on_their_true_attention_only():
    """goal_nav views of any object (attention given from outside, as a reference image names
    it): conditioned on the true attention even in a batch that uses the predicted one, and no
    loss for the attention predictor; other samples train it."""
    from planner.diffusion import Schedule
    from planner.checkpoint import load_checkpoint
    from planner.train import losses, to_tensors

    smp = samples_from_scene("goal_nav", 5, 2)
    d = {f: np.stack([np.asarray(getattr(x, f)) for x in smp]) for f in
         ("rgb", "trav", "attn", "depth", "traj_px", "wp_depth", "task", "scale")}
    net = load_checkpoint(DEFAULT_CHECKPOINT)[0].train()  # trained: its denoiser depends on the attention
    sched = Schedule(net.cfg.diffusion_steps)
    idx = np.arange(len(smp))

    def run(subset, gt):
        torch.manual_seed(0)
        return losses(net, sched, to_tensors({**d, "subset": np.full(len(smp), subset)}, idx), use_gt_attn=gt)

    with torch.no_grad():
        given_pred, given_gt = run("goal_nav", False), run("goal_nav", True)
        own_pred, own_gt = run("goal_table", False), run("goal_table", True)
    assert float(given_pred["diff"]) == pytest.approx(float(given_gt["diff"]), rel=1e-6)
    assert float(given_pred["attn"]) == 0.0
    assert float(own_pred["attn"]) > 0.0
    assert float(own_pred["diff"]) != pytest.approx(float(own_gt["diff"]), rel=1e-6), \
        "the predicted attention conditions the others"


def test_tiny_overfit_loss_falls(tmp_path, pregrasp_samples, explore_samples):
    from planner.train import TrainConfig, train

    write_shard(tmp_path / "pregrasp_0000.npz", pregrasp_samples + explore_samples)
    meta = train(tmp_path, tmp_path / "ck.pt", TrainConfig(steps=80, batch=6, lr=2e-3, threads=2))
    import torch as T

    hist = T.load(tmp_path / "ck.pt", weights_only=False)["history"]
    first, last = np.mean([h["total"] for h in hist[:2]]), np.mean([h["total"] for h in hist[-2:]])
    assert last < 0.7 * first, (first, last)
    assert meta["samples"] == 6
    net = DiffusionPlanner(tmp_path / "ck.pt")
    p = net.plan(pregrasp_samples[0].rgb, "pregrasp")
    assert p.waypoints_px.shape == (K_WAYPOINTS, 2) and np.all(np.isfinite(p.depths_m))


def test_training_holds_out_scenes_for_a_validation_loss_and_writes_mid_run_checkpoints(tmp_path, monkeypatch,
                                                                                        explore_samples):
    """Scene 4's views are the validation set (every 4th scene): never trained on, a loss at every val_every steps
    on the same draw (a model that does not change scores the same), mid-run checkpoints at checkpoint_every, the
    partial one gone when training ends; a folder of validation scenes only is refused."""
    import planner.train as PT

    write_shard(tmp_path / "explore_0000.npz", explore_samples + samples_from_scene("explore", 4, 2))
    saved = []
    real = PT.save_checkpoint
    monkeypatch.setattr(PT, "save_checkpoint", lambda path, *a, **k: (saved.append(Path(path).name), real(path, *a, **k)))
    meta = PT.train(tmp_path, tmp_path / "ck.pt", PT.TrainConfig(steps=20, batch=4, threads=2, val_every_scene=4,
                                                                  val_every=5, checkpoint_every=10))
    assert meta["samples"] == 3 and meta["val_samples"] == 2 and meta["val_scenes"] == 1
    assert [h["step"] for h in meta["val_history"]] == [0, 5, 10, 15, 20]
    assert all(np.isfinite(h["total"]) for h in meta["val_history"])
    assert saved == ["ck.partial.pt", "ck.pt"] and not (tmp_path / "ck.partial.pt").exists()
    frozen = PT.TrainConfig(steps=2, batch=4, lr=0.0, threads=2, val_every_scene=4, val_every=1)
    v = [h["total"] for h in PT.train(tmp_path, tmp_path / "f.pt", frozen, tmp_path / "ck.pt")["val_history"]]
    assert v[0] == pytest.approx(v[-1], rel=1e-6), "the fixed draw: an unchanged model scores the same"
    from planner.label_noise import LabelNoiseConfig

    noisy = PT.TrainConfig(steps=2, batch=4, threads=2, val_every_scene=4, val_every=1, label_noise=LabelNoiseConfig())
    m = PT.train(tmp_path, tmp_path / "n.pt", noisy, tmp_path / "ck.pt")
    assert tuple(m["label_noise"]["depth_scale_error"]) == (0.05, 0.15)
    assert m["val_history"][0]["total"] == pytest.approx(v[0], rel=1e-6), "the validation split keeps exact labels"
    with pytest.raises(ValueError, match="every scene is a validation scene"):
        PT.train(tmp_path, tmp_path / "x.pt", PT.TrainConfig(steps=1, val_every_scene=1))


def test_shipped_checkpoint_loads_and_plans(explore_samples):
    assert DEFAULT_CHECKPOINT.is_file() and DEFAULT_CHECKPOINT.stat().st_size < 20e6
    planner = DiffusionPlanner()
    s = explore_samples[0]
    p = planner.plan(s.rgb, "explore", n_samples=4)
    assert p.samples_px.shape == (4, K_WAYPOINTS + 2, 2)
    path = p.lift(s.T_world_cam, K)
    assert path.points_world.shape == (K_WAYPOINTS, 3) and np.all(np.isfinite(path.points_world))
    assert np.all(np.diff(path.t_s) >= 0)
    with pytest.raises(ValueError, match="uint8"):
        planner.plan(s.rgb.astype(float), "explore")
    with pytest.raises(ValueError, match="task 'fly'"):
        planner.plan(s.rgb, "fly")


def test_device_choice_is_checked_and_auto_takes_what_torch_sees():
    """``--device``: auto is CUDA exactly when torch sees a GPU; a GPU asked for by name on a machine without one,
    or a name that is no device, is an error naming the choices; the planner's tensors live on the chosen device."""
    from planner.device import resolve_device

    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="allowed auto, cpu, cuda"):
        resolve_device("gpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA device"):
            resolve_device("cuda:0")
    planner = DiffusionPlanner(device="auto")
    assert {p.device.type for p in planner.net.parameters()} == {planner.device.type}
    assert planner.sched.abar.device.type == planner.device.type


@pytest.mark.slow
def test_reference_image_attention_finds_the_target_in_most_scenes():
    """Over 8 scenes, the map matched from a reference image (the target seen once from another
    viewpoint) overlaps the target's true mask (mean IoU > 0.4). Tables match worse than the
    single-coloured obstacles (see the README)."""
    from g1_stack.sim.views import SceneRenderer, reference_crop
    from planner.simdata.labels import nav_sample

    planner = DiffusionPlanner()
    ious = []
    for seed in range(20, 28):
        scene = scene_for("goal_nav", seed)
        r = SceneRenderer(scene)
        occ = Occupancy(scene)
        rng = np.random.default_rng(0)
        for v in range(10):
            s = nav_sample(r, occ, "goal_nav", rng, seed, v)
            if s is None:
                continue
            ref = reference_crop(r, scene.item(s.target_item), rng)
            if ref is None:
                continue
            att = planner.attention_from_reference(s.rgb, ref) > 0.5
            m = s.attn.astype(bool)
            ious.append((att & m).sum() / max((att | m).sum(), 1))
            break
        r.close()
    assert len(ious) >= 6
    assert np.mean(ious) > 0.4, ious


def test_sample_score_prefers_a_plan_whose_every_waypoint_is_on_the_predicted_floor():
    """Two samples, mirror images about their median (equal agreement): one has a higher mean
    traversability but one waypoint off the predicted floor; the other passes everywhere at 0.8.
    Navigation picks the second; pre-grasp (no floor term) scores them equal."""
    trav = np.full((64, 64), 0.8)
    trav[:, :32] = 1.0
    trav[10, 20] = 0.0
    a = np.column_stack([np.full(K_WAYPOINTS, 20.0), np.linspace(10, 50, K_WAYPOINTS)])
    b = a.copy()
    b[:, 0] = 44.0
    px = np.stack([np.vstack([a, a[:1], a[-1:]]), np.vstack([b, b[:1], b[-1:]])])
    s = DiffusionPlanner._score(px, trav, "explore")
    assert trav[10, 20] == 0.0 and np.mean(trav[a[:, 1].astype(int), 20]) > 0.8
    assert s[1] > s[0]
    sp = DiffusionPlanner._score(px, trav, "pregrasp")
    assert sp[0] == pytest.approx(sp[1])
