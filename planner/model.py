"""DiffusionAnything planner network (PyTorch), every component named and switchable.

- ``AttentionPredictor``: RGB + task -> attention map logits, so inference needs RGB only.
- context c = [task-mode embedding, depth-scale embedding, Enc_attn(A)].
- ``SpatialFiLM`` at the encoder's four scales (64, 32, 16, 8):
      gamma = gamma_g(c) (1 + M_l(A_l)),   beta = beta_g(c) M_l(A_l),   f' = gamma * f + beta,
  with gamma_g(c) = 1 + linear(c) (zero-initialised, so training starts at identity) and
  M_l(A) = tanh(conv(A)) without bias, so a zero attention map gives global FiLM gamma_g(c) f.
- learned task-by-scale weights W (tasks x scales): pre-grasp starts at 1.0 on the fine scales
  (64, 32) and 0.5 on the coarse ones (16, 8); navigation tasks the other way round (paper).
- decoder with skips (to 32x32) -> traversability logits (auxiliary head, upsampled to 64x64).
- ``Denoiser``: epsilon-prediction over K waypoints plus start and goal as extra output points,
  conditioned on pooled features, the context and the diffusion step.
- trajectory-aligned depth head: decoder features sampled at the waypoints -> depth per waypoint.

Ablation switches (``PlannerConfig``): spatial_film, depth_scale_conditioning, attention,
learned_scale_weights.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from . import K_WAYPOINTS, TASKS

N_POINTS = K_WAYPOINTS + 2  # waypoints, start, goal
FINE, COARSE = (0, 1), (2, 3)


@dataclass
class PlannerConfig:
    width: int = 16
    cond_dim: int = 128
    hidden: int = 256
    diffusion_steps: int = 100
    spatial_film: bool = True
    depth_scale_conditioning: bool = True
    attention: bool = True
    learned_scale_weights: bool = True

    def to_dict(self) -> dict:
        return asdict(self)


def _block(cin, cout, stride, convs: int = 2):
    layers = [nn.Conv2d(cin, cout, 3, stride=stride, padding=1), nn.GroupNorm(4, cout), nn.SiLU()]
    for _ in range(convs - 1):
        layers += [nn.Conv2d(cout, cout, 3, padding=1), nn.GroupNorm(4, cout), nn.SiLU()]
    return nn.Sequential(*layers)


class SpatialFiLM(nn.Module):
    """Spatially varying FiLM at one scale (see module docstring)."""

    def __init__(self, cond_dim: int, channels: int, spatial: bool = True):
        super().__init__()
        self.gamma = nn.Linear(cond_dim, channels)
        self.beta = nn.Linear(cond_dim, channels)
        for lin in (self.gamma, self.beta):
            nn.init.zeros_(lin.weight)
            nn.init.zeros_(lin.bias)
        self.spatial = spatial
        self.mask = nn.Conv2d(1, channels, 3, padding=1, bias=False) if spatial else None

    def forward(self, f: torch.Tensor, c: torch.Tensor, A: torch.Tensor | None) -> torch.Tensor:
        g = 1.0 + self.gamma(c)[:, :, None, None]  # (B, C, 1, 1) global gamma
        b = self.beta(c)[:, :, None, None]
        if not self.spatial:
            return g * f + b  # plain global FiLM (ablation)
        A = torch.zeros_like(f[:, :1]) if A is None else F.interpolate(A, size=f.shape[-2:], mode="area")
        M = torch.tanh(self.mask(A))  # (B, C, H, W); zero attention -> zero mask
        return g * (1.0 + M) * f + b * M


class AttentionPredictor(nn.Module):
    """Small encoder-decoder: RGB and task mode -> attention logits (B, 1, 64, 64)."""

    def __init__(self, width: int = 16):
        super().__init__()
        w = width
        self.task = nn.Embedding(len(TASKS), 2 * w)
        self.e1 = _block(3, w, 2, convs=1)  # 32x32
        self.e2 = _block(w, 2 * w, 2)  # 16x16
        self.d1 = _block(2 * w + w, w, 1, convs=1)  # 32x32
        self.out = nn.Conv2d(w, 1, 1)

    def forward(self, rgb: torch.Tensor, task: torch.Tensor) -> torch.Tensor:
        x1 = self.e1(rgb)
        x2 = self.e2(x1) * (1.0 + self.task(task)[:, :, None, None])
        y = self.d1(torch.cat([F.interpolate(x2, scale_factor=2), x1], 1))
        return F.interpolate(self.out(y), scale_factor=2, mode="bilinear", align_corners=False)


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / half)
    a = t.float()[:, None] * freqs[None]
    return torch.cat([torch.sin(a), torch.cos(a)], dim=1)


class Denoiser(nn.Module):
    """epsilon(x_t, t | cond): residual MLP with FiLM from [step embedding, cond]."""

    def __init__(self, cond_dim: int, hidden: int, n_blocks: int = 4):
        super().__init__()
        self.inp = nn.Linear(N_POINTS * 2, hidden)
        self.cond = nn.Linear(cond_dim + 64, hidden * 2 * n_blocks)
        self.blocks = nn.ModuleList([nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, hidden), nn.SiLU(),
                                                   nn.Linear(hidden, hidden)) for _ in range(n_blocks)])
        self.out = nn.Linear(hidden, N_POINTS * 2)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        h = self.inp(x.flatten(1))
        film = self.cond(torch.cat([cond, timestep_embedding(t, 64)], 1)).chunk(2 * len(self.blocks), dim=1)
        for i, blk in enumerate(self.blocks):
            h = h + blk(h) * (1 + film[2 * i]) + film[2 * i + 1]
        return self.out(h).view(-1, N_POINTS, 2)


class PlannerNet(nn.Module):
    def __init__(self, cfg: PlannerConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or PlannerConfig()
        w, cd = cfg.width, cfg.cond_dim
        self.attn_pred = AttentionPredictor()
        self.e_task = nn.Embedding(len(TASKS), 32)
        self.e_scale = nn.Embedding(2, 16)
        self.enc_attn = nn.Sequential(nn.Conv2d(1, 8, 5, stride=4, padding=2), nn.SiLU(),
                                      nn.Conv2d(8, 16, 5, stride=4, padding=2), nn.SiLU(), nn.Flatten(),
                                      nn.Linear(16 * 4 * 4, cd - 48))
        chans = [w, 2 * w, 4 * w, 6 * w]  # at 64, 32, 16, 8 pixels
        self.enc = nn.ModuleList([_block(3, chans[0], 1, convs=1), _block(chans[0], chans[1], 2),
                                  _block(chans[1], chans[2], 2), _block(chans[2], chans[3], 2)])
        self.film = nn.ModuleList([SpatialFiLM(cd, ch, cfg.spatial_film) for ch in chans])
        W0 = torch.ones(len(TASKS), 4)
        for k, task in enumerate(TASKS):
            fine, coarse = (1.0, 0.5) if task == "pregrasp" else (0.5, 1.0)
            W0[k, list(FINE)] = fine
            W0[k, list(COARSE)] = coarse
        self.scale_weights = nn.Parameter(W0, requires_grad=cfg.learned_scale_weights)
        # decoder to 32x32 (the 64x64 heads upsample): most of the cost of a 64x64 decoder for little gain
        self.dec = nn.ModuleList([_block(chans[3] + chans[2], chans[2], 1, convs=1),
                                  _block(chans[2] + chans[1], chans[1], 1, convs=1)])
        self.trav_head = nn.Conv2d(chans[1], 1, 1)
        self.pool_proj = nn.Linear(chans[3] * 4, cd)
        self.denoiser = Denoiser(2 * cd, cfg.hidden)
        self.depth_head = nn.Sequential(nn.Linear(chans[1] + 2 * cd + 2, 128), nn.SiLU(), nn.Linear(128, 1))

    # -- pieces ---------------------------------------------------------------------------

    def context(self, task, scale, A):
        e_s = self.e_scale(scale) if self.cfg.depth_scale_conditioning else torch.zeros_like(self.e_scale(scale))
        a = self.enc_attn(A) if A is not None else torch.zeros(task.shape[0], self.cfg.cond_dim - 48, device=task.device)
        return torch.cat([self.e_task(task), e_s, a], 1)

    def encode(self, rgb, task, scale, A, attn_logits=None):
        """-> dict(cond (B, 2cd), dec (B, w, 64, 64), trav_logits, attn_logits, A_used).
        ``attn_logits``: the attention predictor's output for this batch if already computed."""
        if attn_logits is None:
            attn_logits = self.attn_pred(rgb, task)
        if not self.cfg.attention:
            A = None
        elif A is None:
            A = torch.sigmoid(attn_logits)
        c = self.context(task, scale, A)
        feats = []
        x = rgb
        for i, (blk, film) in enumerate(zip(self.enc, self.film)):
            x = film(blk(x), c, A) * self.scale_weights[task, i][:, None, None, None]
            feats.append(x)
        y = feats[3]
        for i, blk in enumerate(self.dec):
            skip = feats[2 - i]
            y = blk(torch.cat([F.interpolate(y, size=skip.shape[-2:]), skip], 1))
        pooled = self.pool_proj(F.adaptive_avg_pool2d(feats[3], 2).flatten(1))
        cond = torch.cat([pooled, c], 1)
        trav = F.interpolate(self.trav_head(y), scale_factor=2, mode="bilinear", align_corners=False)
        return {"cond": cond, "dec": y, "trav_logits": trav, "attn_logits": attn_logits, "A": A}

    def depth(self, enc: dict, points_norm: torch.Tensor) -> torch.Tensor:
        """Depth (normalised units) at waypoints given as normalised pixels (B, K, 2) in [-1, 1]."""
        grid = points_norm[:, :, None, :].clamp(-1.5, 1.5)  # (B, K, 1, 2), x = u, y = v
        f = F.grid_sample(enc["dec"], grid, align_corners=True, padding_mode="border")[..., 0].transpose(1, 2)
        cond = enc["cond"][:, None].expand(-1, points_norm.shape[1], -1)
        return self.depth_head(torch.cat([f, cond, points_norm], 2))[..., 0]


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
