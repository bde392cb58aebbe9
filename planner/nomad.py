"""The NoMaD-style baseline (Sridhar et al. 2023, "NoMaD: Goal Masked Diffusion Policies for Navigation and
Exploration"), trained here on the planner's own navigation data (no pretrained weights exist on this machine).

As the NoMaD paper describes it, at this project's scale: a compact CNN encodes the observation (one 64x64 head
camera image; NoMaD stacks a few past frames) into a token, a second CNN encodes the observation stacked with the
goal image into a goal token, a small transformer attends over the tokens with the goal token masked out when
there is no goal (exploration; in training, goal samples are masked half the time), and a 1-D temporal U-Net
(Chi et al.'s ConditionalUnet1D: residual conv blocks with FiLM from the context and the diffusion step) denoises
the waypoints. Waypoints are ground-plane positions in the camera's heading frame (x ahead, y left, metres), not
image pixels with depth: the baseline has no depth head, no traversability head and no attention.

The goal image is a crop around the target: in training, the target cropped from the view itself (the data hold
one view per sample); in evaluation, the reference crop seen from elsewhere, as the planner's ``ref_goal`` gets.
Pre-grasp is not a NoMaD task and has no row.
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from models.g1.camera import head_camera_K
from models.g1.pregrasp import camera_heading_yaw

from . import K_WAYPOINTS, TASKS
from .data import load_dir
from .diffusion import Schedule
from .geometry import lift, square_crop

DEFAULT_NOMAD = Path(__file__).resolve().parent / "checkpoints" / "nomad.pt"
WAYPOINT_SCALE_M = 3.0  # waypoints are trained divided by this
NAV_SUBSETS = ("explore", "goal_nav", "goal_table")  # the navigation subsets of ``planner.data.SUBSETS``


@dataclass
class NomadConfig:
    token_dim: int = 128
    cnn_channels: tuple[int, ...] = (16, 32, 64, 96)  # the compact encoder's stages (stride 2 each; the planner's widths)
    unet_channels: tuple[int, ...] = (64, 128)  # the temporal U-Net's levels (the horizon halves between them)
    diffusion_steps: int = 100
    goal_mask_prob: float = 0.5  # goal samples trained without their goal this often (NoMaD's goal masking)


class ConvEncoder(nn.Module):
    def __init__(self, in_ch: int, channels: tuple[int, ...], out_dim: int):
        super().__init__()
        layers, c = [], in_ch
        for ch in channels:
            layers += [nn.Conv2d(c, ch, 3, stride=2, padding=1), nn.GroupNorm(4, ch), nn.SiLU(),
                       nn.Conv2d(ch, ch, 3, padding=1), nn.GroupNorm(4, ch), nn.SiLU()]
            c = ch
        self.net = nn.Sequential(*layers)
        self.out = nn.Linear(c, out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.net(x).mean((2, 3)))


def step_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    f = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / max(half - 1, 1))
    a = t.float()[:, None] * f[None]
    return torch.cat([a.sin(), a.cos()], 1)


class ResBlock1D(nn.Module):
    """Conv1d -> GroupNorm -> Mish twice, FiLM (scale, bias) from the condition between them, a residual."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int):
        super().__init__()
        self.a = nn.Sequential(nn.Conv1d(c_in, c_out, 3, padding=1), nn.GroupNorm(8, c_out), nn.Mish())
        self.b = nn.Sequential(nn.Conv1d(c_out, c_out, 3, padding=1), nn.GroupNorm(8, c_out), nn.Mish())
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, bias = self.film(cond)[:, :, None].chunk(2, 1)
        return self.b(self.a(x) * (1 + scale) + bias) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """A 1-D U-Net over the waypoint sequence (channels: x, y), conditioned on the context and the step."""

    def __init__(self, in_dim: int, cond_dim: int, channels: tuple[int, ...], step_dim: int = 64):
        super().__init__()
        self.step_dim = step_dim
        self.step_mlp = nn.Sequential(nn.Linear(step_dim, 4 * step_dim), nn.Mish(), nn.Linear(4 * step_dim, step_dim))
        c = cond_dim + step_dim
        dims = [in_dim, *channels]
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
            last = i == len(channels) - 1
            self.down.append(nn.ModuleList([ResBlock1D(a, b, c), ResBlock1D(b, b, c),
                                            nn.Identity() if last else nn.Conv1d(b, b, 3, stride=2, padding=1)]))
        self.mid = nn.ModuleList([ResBlock1D(channels[-1], channels[-1], c), ResBlock1D(channels[-1], channels[-1], c)])
        self.up = nn.ModuleList()  # each level: its skip concatenated, two blocks, then up to the next resolution
        for a, b in zip(reversed(channels[1:]), reversed(channels[:-1])):
            self.up.append(nn.ModuleList([ResBlock1D(2 * a, b, c), ResBlock1D(b, b, c),
                                          nn.ConvTranspose1d(b, b, 4, stride=2, padding=1)]))
        self.final = nn.Sequential(nn.Conv1d(channels[0], channels[0], 3, padding=1), nn.GroupNorm(8, channels[0]),
                                   nn.Mish(), nn.Conv1d(channels[0], in_dim, 1))

    def forward(self, x: torch.Tensor, t: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """x (B, K, 2) noisy waypoints -> the predicted noise (B, K, 2)."""
        cond = torch.cat([context, self.step_mlp(step_embedding(t, self.step_dim))], 1)
        h, skips = x.transpose(1, 2), []
        for r1, r2, down in self.down:
            h = r2(r1(h, cond), cond)
            skips.append(h)
            h = down(h)
        for r in self.mid:
            h = r(h, cond)
        for r1, r2, up in self.up:
            h = up(r2(r1(torch.cat([h, skips.pop()], 1), cond), cond))
        return self.final(h).transpose(1, 2)


class NomadNet(nn.Module):
    def __init__(self, cfg: NomadConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.token_dim
        self.obs_enc = ConvEncoder(3, cfg.cnn_channels, d)
        self.goal_enc = ConvEncoder(6, cfg.cnn_channels, d)  # the observation and the goal image, stacked
        self.pos = nn.Parameter(torch.zeros(2, d))
        self.attn = nn.TransformerEncoder(nn.TransformerEncoderLayer(d, 4, 2 * d, dropout=0.0, batch_first=True), 2,
                                          enable_nested_tensor=False)
        self.unet = ConditionalUnet1D(2, d, cfg.unet_channels)

    def context(self, obs: torch.Tensor, goal: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        """obs, goal (B, 3, 64, 64) in [0, 1]; goal_mask (B,) bool, True: no goal (the goal token masked out)."""
        tokens = torch.stack([self.obs_enc(obs), self.goal_enc(torch.cat([obs, goal], 1))], 1) + self.pos
        pad = torch.stack([torch.zeros_like(goal_mask), goal_mask], 1)
        h = self.attn(tokens, src_key_padding_mask=pad)
        keep = (~pad).float()[..., None]
        return (h * keep).sum(1) / keep.sum(1)


def heading_frame(T_world_cam: np.ndarray) -> tuple[np.ndarray, float]:
    """(origin xy, yaw) of the camera's heading frame on the floor: x ahead, y left."""
    return T_world_cam[:2, 3].copy(), camera_heading_yaw(T_world_cam)


def to_heading(pts_world: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    o, yaw = heading_frame(T_world_cam)
    c, s = np.cos(yaw), np.sin(yaw)
    d = pts_world[:, :2] - o
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1)


def to_world(pts_heading: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    o, yaw = heading_frame(T_world_cam)
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = pts_heading[:, 0], pts_heading[:, 1]
    return np.stack([o[0] + c * x - s * y, o[1] + s * x + c * y, np.zeros(len(x))], 1)


def training_arrays(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The navigation samples of a data set (``planner.data.load_dir``) as NoMaD's inputs: observation, goal image
    (the target cropped from the view; zeros for exploration), whether there is a goal, and the waypoints in the
    heading frame [m]."""
    K = head_camera_K()
    keep = np.isin(d["subset"], NAV_SUBSETS)
    obs, goal, has_goal, wp, seeds = [], [], [], [], []
    for i in np.nonzero(keep)[0]:
        pts = lift(d["traj_px"][i, :K_WAYPOINTS], d["wp_depth"][i], d["T_world_cam"][i], K)
        g = None
        if int(d["task"][i]) == TASKS.index("goal_nav"):
            mask = d["attn"][i].astype(bool)
            if mask.sum() < 4:
                continue
            g = square_crop(d["rgb"][i], mask, 64)
        obs.append(d["rgb"][i])
        goal.append(np.zeros((64, 64, 3), np.uint8) if g is None else g)
        has_goal.append(g is not None)
        wp.append(to_heading(pts, d["T_world_cam"][i]))
        seeds.append(d["scene_seed"][i])
    return {"obs": np.stack(obs), "goal": np.stack(goal), "has_goal": np.array(has_goal),
            "wp": np.stack(wp).astype(np.float32), "scene_seed": np.array(seeds)}


def _images(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(a).float().permute(0, 3, 1, 2) / 255.0


def train_nomad(data_dirs: list[Path], out_path: Path, steps: int = 6000, batch: int = 32, lr: float = 1e-4,
                cfg: NomadConfig | None = None, seed: int = 0, threads: int = 2, val_every_scene: int = 20) -> dict:
    """Train on the navigation samples of ``data_dirs``; scenes whose seed is a multiple of ``val_every_scene``
    are held out for a validation loss. Writes ``out_path`` (weights in half precision, config, metadata) and the
    metadata beside it (``.json``)."""
    from tqdm import tqdm

    cfg = cfg or NomadConfig()
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    parts = [training_arrays(load_dir(p)) for p in data_dirs]
    a = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    held = a["scene_seed"] % val_every_scene == 0
    if held.all():
        raise ValueError(f"{', '.join(map(str, data_dirs))}: every scene is a validation scene (val_every_scene "
                         f"{val_every_scene})")
    tr = {k: v[~held] for k, v in a.items()}
    va = {k: v[held][:256] for k, v in a.items()}
    net = NomadNet(cfg)
    ema = copy.deepcopy(net).requires_grad_(False)
    sched = Schedule(cfg.diffusion_steps)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    warm = max(1, steps // 20)
    lr_sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: min(1.0, (k + 1) / warm) * 0.5 * (1 + np.cos(np.pi * min(k, steps) / max(steps, 1))))

    def loss_of(model, b: dict, mask_draw: np.ndarray) -> torch.Tensor:
        x0 = torch.from_numpy(b["wp"]) / WAYPOINT_SCALE_M
        masked = torch.from_numpy(~b["has_goal"] | mask_draw)
        ctx = model.context(_images(b["obs"]), _images(b["goal"]), masked)
        t = torch.randint(0, sched.steps, (len(x0),))
        eps = torch.randn_like(x0)
        return F.mse_loss(model.unet(sched.add_noise(x0, t, eps), t, ctx), eps)

    def validate() -> float:
        if not len(va["wp"]):
            return float("nan")
        with torch.no_grad(), torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed + 2)
            g = np.random.default_rng(seed + 2).uniform(size=len(va["wp"])) < cfg.goal_mask_prob
            return float(loss_of(ema, va, g))

    n = len(tr["wp"])
    history, val_history = [], []
    t0 = time.time()
    for step in tqdm(range(steps), desc="train nomad", unit="step"):
        if step % 500 == 0:
            val_history.append({"step": step, "diff": validate()})
        idx = rng.integers(0, n, batch)
        b = {k: v[idx] for k, v in tr.items()}
        loss = loss_of(net, b, rng.uniform(size=batch) < cfg.goal_mask_prob)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        lr_sched.step()
        with torch.no_grad():
            for pe, p in zip(ema.parameters(), net.parameters()):
                pe.lerp_(p, 1 - 0.995)
        if step % 10 == 0:
            history.append({"step": step, "diff": float(loss.detach())})
    val_history.append({"step": steps, "diff": validate()})
    meta = {"steps": steps, "batch": batch, "lr": lr, "samples": int(n), "goal_samples": int(tr["has_goal"].sum()),
            "val_samples": int(len(va["wp"])), "data_dirs": [str(p) for p in data_dirs],
            "train_time_s": round(time.time() - t0, 1), "val_history": val_history,
            "parameters": int(sum(p.numel() for p in net.parameters()))}
    out_path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"cfg": asdict(cfg), "state": {k: v.half() for k, v in ema.state_dict().items()}, "meta": meta,
                "history": history[-2000:]}, out_path)
    out_path.with_suffix(".json").write_text(json.dumps({"cfg": asdict(cfg), **meta}, indent=2))
    return meta


class NomadPolicy:
    """``plan(rgb, goal_rgb)``: the waypoints (K, 3) in the world, on the floor; ``goal_rgb`` None explores."""

    def __init__(self, checkpoint: Path | str, threads: int = 2):
        torch.set_num_threads(threads)
        ck = torch.load(Path(checkpoint), map_location="cpu", weights_only=False)
        cfg = NomadConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in ck["cfg"].items()})
        self.net = NomadNet(cfg)
        self.net.load_state_dict({k: v.float() for k, v in ck["state"].items()})
        self.net.eval()
        self.meta = ck["meta"]
        self.sched = Schedule(cfg.diffusion_steps)

    @torch.no_grad()
    def plan(self, rgb: np.ndarray, T_world_cam: np.ndarray, goal_rgb: np.ndarray | None = None,
             n_samples: int = 8, steps: int = 10, seed: int = 0) -> np.ndarray:
        """Waypoints (K, 3) in the world: the sample nearest the samples' median (their consensus)."""
        obs = _images(rgb[None])
        has = goal_rgb is not None
        g = (cv2.resize(goal_rgb, (64, 64), interpolation=cv2.INTER_LINEAR) if has
             else np.zeros((64, 64, 3), np.uint8))
        ctx = self.net.context(obs, _images(g[None]), torch.tensor([not has]))
        ctx = ctx.expand(n_samples, -1)
        gen = torch.Generator().manual_seed(seed)
        xs = self.sched.ddim(lambda x, t: self.net.unet(x, t, ctx), (n_samples, K_WAYPOINTS, 2), steps, gen)
        wp = xs.numpy() * WAYPOINT_SCALE_M
        med = np.median(wp, axis=0)
        best = int(np.argmin(np.linalg.norm(wp - med[None], axis=2).mean(1)))
        return to_world(wp[best], T_world_cam)
