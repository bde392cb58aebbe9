"""Training: L = L_diff + 0.1 L_depth + 0.5 L_trav + 0.3 L_attn, DDPM epsilon loss, EMA weights,
normalisation statistics stored in the checkpoint, a progress bar, a validation loss on held-out scenes (the EMA
weights on a fixed draw of noise), mid-run checkpoints and a loss-curve plot."""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from . import TASKS
from .checkpoint import Normaliser, load_checkpoint, save_checkpoint
from .data import GIVEN_ATTENTION_SUBSETS, load_dir
from .device import resolve_device
from .diffusion import Schedule
from .label_noise import LabelNoiseConfig, degrade_labels
from .model import PlannerConfig, PlannerNet

NORM = Normaliser()  # what new checkpoints are trained in (a fine-tuned one keeps its own)
LAMBDA = {"depth": 0.1, "trav": 0.5, "attn": 0.3}


@dataclass
class TrainConfig:
    steps: int = 3000
    batch: int = 32
    lr: float = 3e-4
    ema: float = 0.995
    teacher_forcing: float = 0.5  # fraction of batches conditioned on ground-truth attention
    seed: int = 0
    threads: int = 2
    device: str = "cpu"  # cpu, cuda, cuda:N, auto (planner.device)
    model: PlannerConfig = field(default_factory=PlannerConfig)
    val_every_scene: int = 20  # scenes whose seed is a multiple of this are held out for the validation loss (0: none)
    val_every: int = 250  # steps between validation losses (of the EMA weights, on a fixed draw)
    val_samples: int = 256
    checkpoint_every: int = 1000  # steps between mid-run checkpoints (OUT.partial.pt, for --init after a stop)
    # the training split's labels degraded as foundation models would give them (label-quality ablation; the
    # validation split keeps the exact ones); None: exact labels
    label_noise: LabelNoiseConfig | None = None


def to_tensors(d: dict[str, np.ndarray], idx: np.ndarray, norm: Normaliser = NORM) -> dict[str, torch.Tensor]:
    rgb = torch.from_numpy(d["rgb"][idx]).float().permute(0, 3, 1, 2) / 255.0
    scale = torch.from_numpy(d["scale"][idx]).long()
    depth_norm = torch.tensor(norm.depth_norm)[scale]
    given = np.isin(d["subset"][idx], GIVEN_ATTENTION_SUBSETS) if "subset" in d else np.zeros(len(idx), bool)
    return {
        "attn_given": torch.from_numpy(given),
        "rgb": rgb,
        "task": torch.from_numpy(d["task"][idx]).long(),
        "scale": scale,
        "trav": torch.from_numpy(d["trav"][idx]).float()[:, None],
        "attn": torch.from_numpy(d["attn"][idx]).float()[:, None],
        "traj": (torch.from_numpy(d["traj_px"][idx]).float() - norm.px_center) / norm.px_scale,
        "depth": torch.from_numpy(d["wp_depth"][idx]).float() / depth_norm[:, None],
    }


def losses(net: PlannerNet, sched: Schedule, b: dict, use_gt_attn: bool) -> dict[str, torch.Tensor]:
    """The training loss of a batch. Samples whose attention is given from outside
    (``attn_given``: goal_nav views of any object, as a reference image names it) are always
    conditioned on their true attention and left out of the attention predictor's loss; the
    others are conditioned on the true attention (``use_gt_attn``) or on the predicted one."""
    given = b.get("attn_given", torch.zeros(len(b["task"]), dtype=torch.bool, device=b["task"].device))
    A, logits = b["attn"], None
    if not use_gt_attn:
        logits = net.attn_pred(b["rgb"], b["task"])  # once: encode reuses it for the attention loss
        A = torch.where(given[:, None, None, None], b["attn"], torch.sigmoid(logits))
    enc = net.encode(b["rgb"], b["task"], b["scale"], A, attn_logits=logits)
    x0 = b["traj"]
    t = torch.randint(0, sched.steps, (x0.shape[0],), device=x0.device)
    eps = torch.randn_like(x0)
    pred = net.denoiser(sched.add_noise(x0, t, eps), t, enc["cond"])
    out = {"diff": F.mse_loss(pred, eps)}
    out["depth"] = F.l1_loss(net.depth(enc, x0[:, :-2]), b["depth"])
    out["trav"] = F.binary_cross_entropy_with_logits(enc["trav_logits"], b["trav"])
    own = ~given
    err = (torch.sigmoid(enc["attn_logits"]) - b["attn"]) ** 2
    out["attn"] = err[own].mean() if own.any() else err.sum() * 0.0
    out["total"] = out["diff"] + sum(LAMBDA[k] * out[k] for k in LAMBDA)
    return out


def train(data_dir: Path | list[Path], out_path: Path, cfg: TrainConfig, init_checkpoint: Path | None = None,
          tasks: tuple[str, ...] | None = None) -> dict:
    from tqdm import tqdm

    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    dirs = list(data_dir) if isinstance(data_dir, (list, tuple)) else [data_dir]
    d = load_dir(dirs)
    if tasks:
        keep = np.isin(d["task"], [TASKS.index(t) for t in tasks])
        d = {k: v[keep] for k, v in d.items()}
    held = (d["scene_seed"] % cfg.val_every_scene == 0) if cfg.val_every_scene > 0 else np.zeros(len(d["task"]), bool)
    if held.all():
        raise ValueError(f"{data_dir}: every scene is a validation scene (val_every_scene {cfg.val_every_scene})")
    d_val = {k: v[held] for k, v in d.items()}
    d = {k: v[~held] for k, v in d.items()}
    if cfg.label_noise is not None:
        d, _ = degrade_labels(d, cfg.label_noise, cfg.seed + 3)
    val_idx = np.random.default_rng(cfg.seed + 1).permutation(len(d_val["task"]))[:cfg.val_samples]
    n = len(d["task"])
    init_meta, norm = None, NORM
    if init_checkpoint is not None:
        net, norm, ck0 = load_checkpoint(init_checkpoint)
        init_meta = ck0.get("meta")
    else:
        net = PlannerNet(cfg.model)
    dev = resolve_device(cfg.device)
    net.to(dev)
    ema = copy.deepcopy(net).requires_grad_(False)
    sched = Schedule(net.cfg.diffusion_steps, device=dev)
    opt = torch.optim.AdamW([p for p in net.parameters() if p.requires_grad], lr=cfg.lr, weight_decay=1e-4)
    warm = max(1, cfg.steps // 20)
    lr_sched = torch.optim.lr_scheduler.LambdaLR(  # linear warm-up, then cosine decay
        opt, lambda k: min(1.0, (k + 1) / warm) * 0.5 * (1 + np.cos(np.pi * min(k, cfg.steps) / max(cfg.steps, 1))))
    history, val_history = [], []

    def validate(step: int) -> None:
        if len(val_idx) == 0:
            return
        with torch.no_grad(), torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed + 2)  # the same noise and diffusion steps at every validation
            parts = [losses(ema, sched, {k: v.to(dev) for k, v in to_tensors(d_val, val_idx[i:i + 64], norm).items()},
                            use_gt_attn=True) for i in range(0, len(val_idx), 64)]
        val_history.append({"step": step, **{k: float(np.mean([float(p[k]) for p in parts])) for k in parts[0]}})

    def meta_now(step: int) -> dict:
        return {"train_steps": step, "batch": cfg.batch, "samples": n, "val_samples": int(len(val_idx)),
                "val_scenes": int(len(np.unique(d_val["scene_seed"]))), "train_time_s": round(time.time() - t0, 1),
                "tasks": list(tasks or TASKS), "data_dir": str(dirs[0]) if len(dirs) == 1 else [str(p) for p in dirs], "device": str(dev),
                "val_loss": val_history[-1] if val_history else None,
                "label_noise": None if cfg.label_noise is None else dataclasses.asdict(cfg.label_noise),
                "subsets": {k: int(v) for k, v in zip(*np.unique(d["subset"], return_counts=True))} if "subset" in d
                else None}

    t0 = time.time()
    bar = tqdm(range(cfg.steps), desc="train planner", unit="step")
    for step in bar:
        if cfg.val_every > 0 and step % cfg.val_every == 0:
            validate(step)
        if cfg.checkpoint_every > 0 and step and step % cfg.checkpoint_every == 0:
            save_checkpoint(out_path.with_suffix(".partial.pt"), copy.deepcopy(ema).cpu(), meta_now(step), history, norm)
        idx = rng.integers(0, n, cfg.batch)
        b = {k: v.to(dev) for k, v in to_tensors(d, idx, norm).items()}
        ls = losses(net, sched, b, use_gt_attn=rng.uniform() < cfg.teacher_forcing)
        opt.zero_grad()
        ls["total"].backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        lr_sched.step()
        with torch.no_grad():
            for pe, p in zip(ema.parameters(), net.parameters()):
                pe.lerp_(p, 1 - cfg.ema)
        if step % 10 == 0:
            history.append({"step": step, **{k: float(v.detach()) for k, v in ls.items()}})
            bar.set_postfix(loss=f"{float(ls['total'].detach()):.3f}")
    validate(cfg.steps)
    train_s = time.time() - t0
    meta = meta_now(cfg.steps)
    meta["val_history"] = val_history
    if init_meta:  # fine-tuned: the lineage and the totals
        meta["continued_from"] = init_meta
        meta["total_train_steps"] = int(init_meta.get("total_train_steps", init_meta["train_steps"])) + cfg.steps
        meta["total_train_time_s"] = round(float(init_meta.get("total_train_time_s", init_meta["train_time_s"])) + train_s, 1)
    save_checkpoint(out_path, ema.cpu(), meta, history, norm)
    out_path.with_suffix(".partial.pt").unlink(missing_ok=True)
    out_path.with_suffix(".partial.json").unlink(missing_ok=True)
    _plot_losses(history, out_path.with_suffix(".losses.png"), val_history)
    return meta


def _plot_losses(history: list[dict], path: Path, val_history: list[dict] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    steps = [h["step"] for h in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    for k in ("total", "diff", "depth", "trav", "attn"):
        v = np.array([h[k] for h in history])
        sm = np.convolve(v, np.ones(10) / 10, mode="valid") if len(v) > 20 else v
        ax.plot(steps[len(steps) - len(sm):], sm, label=k)
    if val_history:
        ax.plot([h["step"] for h in val_history], [h["total"] for h in val_history], "k.-", label="total, validation")
    ax.set(xlabel="step", ylabel="loss", yscale="log", title="planner training losses (10-point mean)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
