"""Labels degraded as foundation models would give them, for the label-quality ablation (``planner train
--label-noise``): the simulator's exact traversability and attention masks and depths play AnyTraverse's and
Depth-Pro's roles; here they get what those models get wrong: wobbly mask boundaries, holes in the traversable
floor (missed patches) and a per-image depth scale error. Each sample's degradation is drawn once (a model's error
on an image is systematic, not fresh noise every epoch). The trajectory pixels stay those planned on the true
floor: only what the perception models supply is degraded."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class LabelNoiseConfig:
    # masks' boundaries move in and out by a smooth random field of a tenth of the mask's size (sqrt of its area),
    # 0.5 to this many pixels (std, of a 64x64 label): a small object's outline is as uncertain as a large one's,
    # relative to its size
    boundary_px: float = 2.0
    boundary_blur_px: float = 2.0  # the field's spatial scale (sigma of the smoothing) [px]
    holes: tuple[int, int] = (0, 3)  # holes cut into each traversability mask, at most/least
    hole_radius_px: tuple[float, float] = (2.0, 6.0)
    depth_scale_error: tuple[float, float] = (0.05, 0.15)  # |relative error| of each image's depth scale

    def validate(self) -> None:
        lo, hi = self.depth_scale_error
        if not 0.0 <= lo <= hi < 1.0:
            raise ValueError(f"label_noise.depth_scale_error: need 0 <= lo <= hi < 1, got {self.depth_scale_error}")
        if self.boundary_px < 0 or self.holes[0] < 0 or self.holes[1] < self.holes[0]:
            raise ValueError(f"label_noise: boundary_px >= 0 and 0 <= holes[0] <= holes[1] required, got "
                             f"{self.boundary_px}, {self.holes}")


def wobble_boundary(mask: np.ndarray, band_px: float, blur_px: float, rng) -> np.ndarray:
    """``mask`` (H, W) {0, 1} with its boundary moved in and out by a smooth random field: the signed distance to
    the boundary plus smoothed noise of a tenth of the mask's size (the square root of its area), 0.5 to
    ``band_px`` pixels (standard deviation)."""
    m = mask.astype(np.uint8)
    if band_px <= 0 or not m.any() or m.all():
        return m
    amp = float(np.clip(0.1 * np.sqrt(m.sum()), 0.5, band_px))
    inside = cv2.distanceTransform(m, cv2.DIST_L2, 3)
    outside = cv2.distanceTransform(1 - m, cv2.DIST_L2, 3)
    sdf = np.where(m > 0, inside - 0.5, 0.5 - outside)
    noise = cv2.GaussianBlur(rng.standard_normal(mask.shape).astype(np.float32), (0, 0), blur_px)
    noise /= max(float(noise.std()), 1e-6)
    return (sdf + amp * noise > 0).astype(np.uint8)


def cut_holes(mask: np.ndarray, n: int, radius_px: tuple[float, float], rng) -> np.ndarray:
    """``n`` elliptical holes centred on pixels of ``mask`` (missed patches of floor)."""
    out = mask.astype(np.uint8).copy()
    ys, xs = np.nonzero(out)
    for _ in range(n if len(ys) else 0):
        i = rng.integers(len(ys))
        ax = tuple(int(round(r)) for r in rng.uniform(*radius_px, 2))
        cv2.ellipse(out, (int(xs[i]), int(ys[i])), ax, float(rng.uniform(0, 180)), 0, 360, 0, -1)
    return out


def degrade_labels(d: dict[str, np.ndarray], cfg: LabelNoiseConfig, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """A copy of the data set ``d`` (``planner.data.load_dir``'s arrays) with degraded ``trav``, ``attn``,
    ``wp_depth`` and ``depth``; and each sample's depth scale factor (n,)."""
    cfg.validate()
    rng = np.random.default_rng(seed)
    n = len(d["task"])
    out = dict(d)
    trav, attn = d["trav"].copy(), d["attn"].copy()
    for i in range(n):
        t = wobble_boundary(trav[i], cfg.boundary_px, cfg.boundary_blur_px, rng)
        trav[i] = cut_holes(t, int(rng.integers(cfg.holes[0], cfg.holes[1] + 1)), cfg.hole_radius_px, rng)
        attn[i] = wobble_boundary(attn[i], cfg.boundary_px, cfg.boundary_blur_px, rng)
    scale = 1.0 + rng.choice([-1.0, 1.0], n) * rng.uniform(*cfg.depth_scale_error, n)
    out["trav"], out["attn"] = trav, attn
    out["wp_depth"] = (d["wp_depth"] * scale[:, None]).astype(d["wp_depth"].dtype)
    out["depth"] = (d["depth"].astype(np.float32) * scale[:, None, None]).astype(d["depth"].dtype)
    return out, scale
