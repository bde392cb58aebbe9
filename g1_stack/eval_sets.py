"""The seed discipline (``g1_stack/eval_sets.yaml``): development seeds for tuning, reporting seeds for results.
``require`` raises where a command would read seeds of the wrong kind."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from models.config import ConfigError, from_dict

EVAL_SETS = Path(__file__).parent / "eval_sets.yaml"


@dataclass
class SeedSets:
    closed_loop: str
    planner_scenes: str


@dataclass
class EvalSets:
    development: SeedSets
    reporting: SeedSets


def _span(text: str, path: str) -> range:
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise ConfigError(f"{path}: expected A:B, got {text!r}") from None
    if b <= a:
        raise ConfigError(f"{path}: {text!r} holds no seed")
    return range(a, b)


def load(path: Path = EVAL_SETS) -> EvalSets:
    sets = from_dict(EvalSets, yaml.safe_load(Path(path).read_text()), "")
    for kind in ("development", "reporting"):
        for name in ("closed_loop", "planner_scenes"):
            _span(getattr(getattr(sets, kind), name), f"{path}: {kind}.{name}")
    dev, rep = (_span(sets.development.closed_loop, ""), _span(sets.reporting.closed_loop, ""))
    if dev.start < rep.stop and rep.start < dev.stop:
        raise ConfigError(f"{path}: development.closed_loop and reporting.closed_loop overlap")
    return sets


def require(seeds: list[int], kind: str, what: str, name: str = "closed_loop", path: Path = EVAL_SETS) -> None:
    """Raise unless every seed is in the ``kind`` set (``development`` or ``reporting``) ``name``; ``what``: the
    command, for the message."""
    sets = load(path)
    allowed = _span(getattr(getattr(sets, kind), name), "")
    bad = [s for s in seeds if s not in allowed]
    if bad:
        raise ValueError(f"{what}: seeds {bad[:5]}{' ...' if len(bad) > 5 else ''} are not {kind} seeds; "
                         f"{kind}.{name} is {allowed.start}:{allowed.stop} ({path})")
