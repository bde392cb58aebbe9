"""DDPM noise schedule, training targets, and samplers: DDPM (as in the paper) and DDIM
(deterministic, few steps) for speed."""

from __future__ import annotations

import torch


class Schedule:
    """Linear beta schedule (Ho et al. 2020) over ``steps`` diffusion steps, its tensors on ``device``. Sampling
    noise is drawn on the CPU (from the caller's generator) and moved, so a seed gives the same plan on any device
    up to the device's arithmetic."""

    def __init__(self, steps: int = 100, beta_start: float = 1e-4, beta_end: float = 0.02, device="cpu"):
        self.steps, self.device = steps, torch.device(device)
        self.betas = torch.linspace(beta_start, beta_end * 100 / steps, steps).to(self.device)
        self.alphas = 1.0 - self.betas
        self.abar = torch.cumprod(self.alphas, 0)

    def _noise(self, shape, generator) -> torch.Tensor:
        return torch.randn(shape, generator=generator).to(self.device)

    def add_noise(self, x0: torch.Tensor, t: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        a = self.abar[t].view(-1, *([1] * (x0.dim() - 1)))
        return a.sqrt() * x0 + (1 - a).sqrt() * eps

    @torch.no_grad()
    def ddpm(self, eps_fn, shape, generator=None) -> torch.Tensor:
        """Ancestral DDPM sampling over all steps."""
        x = self._noise(shape, generator)
        for t in reversed(range(self.steps)):
            tt = torch.full((shape[0],), t, dtype=torch.long, device=self.device)
            eps = eps_fn(x, tt)
            a, ab, b = self.alphas[t], self.abar[t], self.betas[t]
            mean = (x - b / (1 - ab).sqrt() * eps) / a.sqrt()
            if t > 0:
                var = b * (1 - self.abar[t - 1]) / (1 - ab)
                x = mean + var.sqrt() * self._noise(shape, generator)
            else:
                x = mean
        return x

    @torch.no_grad()
    def ddim(self, eps_fn, shape, n_steps: int = 10, generator=None) -> torch.Tensor:
        """Deterministic DDIM (eta = 0) on ``n_steps`` evenly spaced steps."""
        ts = torch.linspace(self.steps - 1, 0, n_steps).round().long().tolist()
        x = self._noise(shape, generator)
        for i, t in enumerate(ts):
            tt = torch.full((shape[0],), t, dtype=torch.long, device=self.device)
            eps = eps_fn(x, tt)
            ab = self.abar[t]
            x0 = (x - (1 - ab).sqrt() * eps) / ab.sqrt()
            x0 = x0.clamp(-3, 3)
            ab_prev = self.abar[ts[i + 1]] if i + 1 < len(ts) else torch.tensor(1.0, device=self.device)
            x = ab_prev.sqrt() * x0 + (1 - ab_prev).sqrt() * eps
        return x
