"""Planner checkpoints: the network's config and weights (stored half precision) with the normalisation its
inputs and outputs were trained in, so a checkpoint is self-contained (the policy reads the normaliser from it)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from .model import PlannerConfig, PlannerNet


@dataclass(frozen=True)
class Normaliser:
    """Pixels and depths to and from the network's units: px_n = (px - px_center) / px_scale; depth_n = depth in
    the scale's unit / depth_norm[scale]; depth [m] = depth_n * depth_norm[scale] * depth_units_m[scale]."""

    px_center: float = 31.5  # 64x64 image: pixels -> [-1, 1]
    px_scale: float = 32.0
    depth_norm: tuple[float, float] = (4.0, 100.0)  # per depth scale: metres for navigation, centimetres for pre-grasp
    depth_units_m: tuple[float, float] = (1.0, 0.01)

    def pixels(self, x_n):
        """Network units -> pixels (array or tensor)."""
        return x_n * self.px_scale + self.px_center

    def depth_m(self, depth_n, scale: int):
        """Network depth -> metres along the optical axis."""
        return depth_n * self.depth_norm[scale] * self.depth_units_m[scale]

    def as_dict(self) -> dict:
        return {**asdict(self), "depth_norm": list(self.depth_norm), "depth_units_m": list(self.depth_units_m),
                "rgb": "uint8 / 255"}

    @classmethod
    def from_dict(cls, d: dict) -> "Normaliser":
        return cls(float(d["px_center"]), float(d["px_scale"]), tuple(float(v) for v in d["depth_norm"]),
                   tuple(float(v) for v in d["depth_units_m"]))


def save_checkpoint(path: Path, net: PlannerNet, meta: dict, history: list[dict],
                    normaliser: Normaliser = Normaliser()) -> None:
    """``path`` (.pt) and its metadata beside it (.json)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.half() if v.is_floating_point() else v for k, v in net.state_dict().items()}
    torch.save({"config": net.cfg.to_dict(), "state_dict": state, "meta": meta, "normalisation": normaliser.as_dict(),
                "history": history[-2000:]}, path)
    (path.with_suffix(".json")).write_text(json.dumps(meta, indent=2))


def load_checkpoint(path: Path, map_location: str = "cpu") -> tuple[PlannerNet, Normaliser, dict]:
    """(network in eval mode, its normaliser, the whole checkpoint dict)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"planner checkpoint {path} not found; train one with `g1-stack planner train`")
    ck = torch.load(path, map_location=map_location, weights_only=False)
    net = PlannerNet(PlannerConfig(**ck["config"]))
    net.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in ck["state_dict"].items()})
    net.eval()
    return net, Normaliser.from_dict(ck["normalisation"]), ck
