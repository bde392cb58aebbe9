"""Inference: RGB (and task) -> several diffusion samples -> scored choice -> Plan -> Path3D.

Modes switch through context alone (task mode, depth scale, attention): ``goal_nav`` with the
attention predictor's map is the autonomous goal; ``goal_nav`` with a map matched from a
reference image is an image goal (``attention_from_reference``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:
    import torch
except ModuleNotFoundError as e:  # the planner extra: the walker and the reach run without it
    raise ModuleNotFoundError("the planner needs torch: pip install 'g1-stack[planner]' (on a Jetson, NVIDIA's "
                              "torch build)", name="torch") from e
import torch.nn.functional as F

from . import K_WAYPOINTS, TASK_SCALE, TASKS
from .checkpoint import load_checkpoint
from .device import resolve_device
from .diffusion import Schedule
from .geometry import Path3D, lift

DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "planner.pt"


@dataclass
class Plan:
    """One chosen plan. Pixels are (u, v) in the 64x64 image."""

    task: str
    waypoints_px: np.ndarray  # (K, 2)
    start_px: np.ndarray  # (2,)
    goal_px: np.ndarray  # (2,)
    depths_m: np.ndarray  # (K,) along the optical axis
    score: float
    samples_px: np.ndarray  # (S, K + 2, 2) every sample
    scores: np.ndarray  # (S,)
    attention: np.ndarray  # (64, 64) in [0, 1], the map the plan was conditioned on
    traversability: np.ndarray  # (64, 64) predicted probability

    def lift(self, T_world_cam: np.ndarray, K: np.ndarray) -> Path3D:
        return Path3D.from_points(lift(self.waypoints_px, self.depths_m, T_world_cam, K))


class DiffusionPlanner:
    def __init__(self, checkpoint: Path | str = DEFAULT_CHECKPOINT, threads: int = 2, device: str = "cpu"):
        """``device``: cpu, cuda, cuda:N or auto (a GPU when there is one); see ``planner.device``."""
        torch.set_num_threads(threads)
        self.device = resolve_device(device)
        self.net, self.norm, self.ck = load_checkpoint(Path(checkpoint))
        self.net.to(self.device)
        self.sched = Schedule(self.net.cfg.diffusion_steps, device=self.device)

    @torch.no_grad()
    def plan(self, rgb: np.ndarray, task: str, attention: np.ndarray | None = None, n_samples: int = 8,
             sampler: str = "ddim", steps: int = 10, seed: int = 0) -> Plan:
        """Plan from one (64, 64, 3) uint8 image. ``attention`` overrides the predicted map."""
        if task not in TASKS:
            raise ValueError(f"task {task!r}: allowed {', '.join(TASKS)}")
        if rgb.shape != (64, 64, 3) or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be a (64, 64, 3) uint8 image, got {rgb.shape} {rgb.dtype}")
        dev = self.device
        x = torch.from_numpy(rgb).float().permute(2, 0, 1)[None].to(dev) / 255.0
        ti = torch.tensor([TASKS.index(task)], device=dev)
        si = torch.tensor([TASK_SCALE[task]], device=dev)
        A = None if attention is None else torch.from_numpy(np.asarray(attention, np.float32))[None, None].to(dev)
        enc = self.net.encode(x, ti, si, A)
        S = n_samples
        encS = {k: (v.expand(S, *v.shape[1:]) if torch.is_tensor(v) else v) for k, v in enc.items()}

        def eps_fn(xt, t):
            return self.net.denoiser(xt, t, encS["cond"])

        g = torch.Generator().manual_seed(seed)
        shape = (S, K_WAYPOINTS + 2, 2)
        xs = self.sched.ddim(eps_fn, shape, steps, g) if sampler == "ddim" else self.sched.ddpm(eps_fn, shape, g)
        xs = xs.cpu()
        px = self.norm.pixels(xs)  # (S, K + 2, 2)
        trav = torch.sigmoid(enc["trav_logits"])[0, 0].cpu().numpy()
        scores = self._score(px.numpy(), trav, task)
        best = int(np.argmax(scores))
        depth_n = self.net.depth({k: v[:1] if torch.is_tensor(v) else v for k, v in encS.items()},
                                 xs[best:best + 1, :K_WAYPOINTS].to(dev))[0].cpu().numpy()
        depth_m = self.norm.depth_m(depth_n, TASK_SCALE[task])
        p = px[best].numpy()
        A_used = enc["A"][0, 0].cpu().numpy() if enc["A"] is not None else np.zeros((64, 64), np.float32)
        return Plan(task, p[:K_WAYPOINTS], p[K_WAYPOINTS], p[K_WAYPOINTS + 1], depth_m, float(scores[best]),
                    px.numpy(), scores, A_used, trav)

    @staticmethod
    def _score(px: np.ndarray, trav: np.ndarray, task: str) -> np.ndarray:
        """Higher is better: agreement with the other samples (medoid-like) and, for navigation,
        the predicted traversability under the waypoints, on average and at the worst one (the
        paper's own-prediction check: a sample with one waypoint off the predicted floor loses
        to one that passes; on held-out explore views this takes the lifted-waypoint
        collisions from 3 to 1 in 80 with goal navigation unchanged)."""
        wp = px[:, :K_WAYPOINTS]
        med = np.median(wp, axis=0)
        consensus = -np.mean(np.linalg.norm(wp - med[None], axis=2), axis=1) / 8.0
        if task == "pregrasp":
            return consensus
        uv = np.clip(np.round(wp).astype(int), 0, 63)
        under = trav[uv[..., 1], uv[..., 0]]
        return under.mean(axis=1) + under.min(axis=1) + consensus

    @torch.no_grad()
    def attention_from_reference(self, rgb: np.ndarray, ref_rgb: np.ndarray) -> np.ndarray:
        """Attention map (64, 64) for the object shown once in ``ref_rgb`` (object-centred crop).

        Feature matching between the reference's centre and every scene location: colour
        (chromaticity and brightness) and the planner's own first-scale encoder features, by
        cosine similarity; locations the planner predicts as floor are suppressed (a goal object
        is not floor). The result is normalised to its maximum and sharpened.
        """
        def feats(img):
            x = torch.from_numpy(np.ascontiguousarray(img)).float().permute(2, 0, 1)[None].to(self.device) / 255.0
            x = F.interpolate(x, size=(64, 64), mode="bilinear", align_corners=False)
            chroma = x / (x.sum(1, keepdim=True) + 1e-3)
            learned = F.normalize(self.net.enc[0](x), dim=1)
            return x, chroma, learned

        xs, cs, ls = feats(rgb)
        xr, cr, lr = feats(ref_rgb)
        c_ref = cr[..., 24:40, 24:40].mean((2, 3), keepdim=True)  # the crop is centred on the object
        b_ref = xr[..., 24:40, 24:40].mean((1, 2, 3))[:, None, None]
        l_ref = F.normalize(lr[..., 24:40, 24:40].mean((2, 3), keepdim=True), dim=1)
        colour = torch.exp(-((cs - c_ref) ** 2).sum(1) / 0.004) * torch.exp(-((xs.mean(1) - b_ref) ** 2) / 0.15)
        learned = (ls * l_ref).sum(1).clamp(min=0)
        score = colour * (0.5 + 0.5 * learned)
        dev = self.device
        ti = torch.tensor([TASKS.index("goal_nav")], device=dev)
        enc = self.net.encode(xs, ti, torch.tensor([TASK_SCALE["goal_nav"]], device=dev),
                              torch.zeros(1, 1, 64, 64, device=dev))
        score = score * (1.0 - torch.sigmoid(enc["trav_logits"])[:, 0])
        score = score / score.max().clamp(min=1e-6)
        return torch.clamp((score[0] - 0.3) / 0.4, 0.0, 1.0).cpu().numpy().astype(np.float32)
