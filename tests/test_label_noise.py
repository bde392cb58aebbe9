"""The label-quality ablation's degradation: boundaries moved smoothly and only near the boundary, holes only
removing floor, one depth scale error per image within its range, the trajectories untouched."""

import cv2
import numpy as np
import pytest

from planner.label_noise import LabelNoiseConfig, cut_holes, degrade_labels, wobble_boundary


def _disc(r: int) -> np.ndarray:
    m = np.zeros((64, 64), np.uint8)
    cv2.circle(m, (32, 32), r, 1, -1)
    return m


def test_wobbled_boundary_moves_only_near_the_boundary_and_keeps_the_shape():
    m = _disc(16)
    out = wobble_boundary(m, 2.0, 2.0, np.random.default_rng(0))
    changed = out != m
    assert changed.any()
    dist = cv2.distanceTransform(1 - cv2.Canny(m * 255, 1, 1) // 255, cv2.DIST_L2, 3)  # from the true boundary
    assert dist[changed].max() <= 8.0  # noise of std 2 px: within 4 sigma
    iou = (out & m).sum() / (out | m).sum()
    assert 0.75 < iou < 0.99, iou
    small = _disc(3)  # a small object keeps most of itself: its band scales with its size
    s = wobble_boundary(small, 2.0, 2.0, np.random.default_rng(1))
    assert (s & small).sum() / (s | small).sum() > 0.4


def test_holes_only_remove_floor():
    m = _disc(20)
    out = cut_holes(m, 3, (3.0, 5.0), np.random.default_rng(0))
    assert not (out & ~m.astype(bool)).any() and out.sum() < m.sum()


def test_degraded_data_set_scales_each_image_depth_once_and_keeps_trajectories():
    n = 40
    rng = np.random.default_rng(0)
    d = {"task": np.zeros(n, int), "trav": np.stack([_disc(20)] * n), "attn": np.stack([_disc(6)] * n),
         "wp_depth": rng.uniform(0.5, 3.0, (n, 8)).astype(np.float32),
         "depth": rng.uniform(0.5, 3.0, (n, 64, 64)).astype(np.float16),
         "traj_px": rng.uniform(0, 63, (n, 10, 2)).astype(np.float32)}
    before = {k: v.copy() for k, v in d.items()}
    out, scale = degrade_labels(d, LabelNoiseConfig(), seed=5)
    err = np.abs(scale - 1.0)
    assert ((err >= 0.05 - 1e-12) & (err <= 0.15 + 1e-12)).all() and (scale > 1).any() and (scale < 1).any()
    np.testing.assert_allclose(out["wp_depth"], before["wp_depth"] * scale[:, None], rtol=1e-6)
    np.testing.assert_allclose(out["depth"].astype(float), before["depth"].astype(float) * scale[:, None, None],
                               rtol=2e-3)
    assert out["traj_px"] is d["traj_px"]
    for k in before:  # the input is left as it was
        np.testing.assert_array_equal(d[k], before[k])
    assert (out["trav"] != d["trav"]).any() and (out["attn"] != d["attn"]).any()
    again, scale2 = degrade_labels(d, LabelNoiseConfig(), seed=5)
    np.testing.assert_array_equal(again["trav"], out["trav"])
    np.testing.assert_array_equal(scale2, scale)
    with pytest.raises(ValueError, match="depth_scale_error"):
        degrade_labels(d, LabelNoiseConfig(depth_scale_error=(0.2, 0.1)), seed=5)
