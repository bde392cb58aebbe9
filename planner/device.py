"""Which torch device the planner runs on: ``cpu``, ``cuda`` / ``cuda:N``, or ``auto`` (the first GPU when torch
sees one, else the CPU). A GPU asked for by name that torch cannot see is an error, not a silent CPU run."""

from __future__ import annotations

import torch

CHOICES = ("auto", "cpu", "cuda", "cuda:N")


def resolve_device(name: str | torch.device = "cpu") -> torch.device:
    if isinstance(name, torch.device):
        return name
    name = str(name).strip().lower()
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit()):
        if not torch.cuda.is_available():
            raise ValueError(f"--device {name}: torch sees no CUDA device here (torch {torch.__version__}, "
                             f"built with CUDA {torch.version.cuda}); use cpu or auto")
        index = int(name[5:]) if ":" in name else 0
        if index >= torch.cuda.device_count():
            raise ValueError(f"--device {name}: there are {torch.cuda.device_count()} CUDA devices")
        return torch.device(name)
    raise ValueError(f"--device {name!r}: allowed {', '.join(CHOICES)}")
