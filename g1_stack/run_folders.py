"""The layout of a results folder: ``seed_<N>/`` run folders (``metrics.json``, ``error.txt``, traces, plots) and
the folder's own ``summary.json`` and report files."""

from __future__ import annotations

import json
from pathlib import Path

RESULT_FILES = ("summary.json", "report.md", "report.json", "errors.png")


def seed_dirs(out_dir: Path) -> dict[int, Path]:
    """seed -> its folder, for every ``seed_<N>`` folder in ``out_dir``."""
    found = {}
    for d in Path(out_dir).glob("seed_*"):
        tail = d.name[len("seed_"):]
        if d.is_dir() and tail.lstrip("-").isdigit():
            found[int(tail)] = d
    return found


def read_json(path: Path):
    """The file's JSON, or None when it is missing or not whole."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def seeds_field(seeds: list[int]) -> list[int]:
    """summary.json's ``seeds``: [A, B] for a contiguous A..B-1, else the list itself (``seed_list`` is always the
    list)."""
    return [seeds[0], seeds[-1] + 1] if seeds == list(range(seeds[0], seeds[-1] + 1)) else seeds
