"""``g1-stack compare A B``: are two sets of runs the same? Seeded runs are deterministic, so a change that should
not alter behaviour must leave every metric and trace identical; this finds the runs and keys where it did not.

``A`` and ``B`` are run folders (one ``metrics.json``) or trees of them (``validate`` outputs, or a folder of those):
runs are paired by their path below ``A`` and ``B``. Timings (wall time, real-time factor, per-plan and per-IK-
iteration milliseconds) differ from run to run and are left out. Keys that only ``B`` has are listed as additions;
they do not make the runs differ (a new metric changes no old one).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

TIMING_KEYS = frozenset({"wall_time_s", "real_time_factor", "plan_ms_mean", "ik_ms_per_iter", "plan_ms",
                         "walker_tick_ms"})


def _diff(a, b, path: str, out: list[str], rel_tol: float, added: list[str] | None = None) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in TIMING_KEYS:
                continue
            p = f"{path}.{k}" if path else k
            if k not in b:
                out.append(f"{p}: only in A")
            elif k not in a:
                if added is not None:
                    added.append(p)
            else:
                _diff(a[k], b[k], p, out, rel_tol, added)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items against {len(b)}")
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                _diff(x, y, f"{path}[{i}]", out, rel_tol, added)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) \
            and not isinstance(b, bool):
        same = a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=rel_tol, abs_tol=0.0)
        if not same:
            out.append(f"{path}: {a!r} against {b!r}")
    elif a != b:
        out.append(f"{path}: {a!r} against {b!r}")


def _trace_diff(fa: Path, fb: Path) -> list[str]:
    if not fb.is_file():
        return [f"{fa.name}: only in A"]
    za = np.load(fa, allow_pickle=False)
    zb = np.load(fb, allow_pickle=False)
    if isinstance(za, np.ndarray):
        za, zb = {"": za}, {"": zb}
    out = []
    for k in sorted(set(za.keys()) | set(zb.keys())):
        if k not in za or k not in zb:
            out.append(f"{fa.name}[{k}]: only in {'B' if k not in za else 'A'}")
        elif za[k].shape != zb[k].shape or not np.array_equal(za[k], zb[k], equal_nan=True):
            out.append(f"{fa.name}[{k}]: differs (shape {za[k].shape} against {zb[k].shape})")
    return out


def compare(a: Path, b: Path, rel_tol: float = 0.0) -> dict[str, dict[str, list[str]]]:
    """Per run (its path below ``a``): {"differences": [...], "added": [keys only B has]}; identical where the
    differences are empty. Raises if ``a`` holds no runs."""
    runs = sorted(p.parent for p in Path(a).rglob("metrics.json"))
    if not runs:
        raise FileNotFoundError(f"{a}: no metrics.json below it")
    result = {}
    for run in runs:
        rel = run.relative_to(a)
        other = Path(b) / rel
        if not (other / "metrics.json").is_file():
            result[str(rel)] = {"differences": ["missing in B"], "added": []}
            continue
        out: list[str] = []
        added: list[str] = []
        _diff(json.loads((run / "metrics.json").read_text()), json.loads((other / "metrics.json").read_text()),
              "", out, rel_tol, added)
        for trace in sorted(run.glob("trace.np[yz]")):
            out += _trace_diff(trace, other / trace.name)
        result[str(rel)] = {"differences": out, "added": added}
    return result


def format_comparison(result: dict[str, dict[str, list[str]]], max_lines: int = 8) -> str:
    lines = []
    for run, r in result.items():
        diffs = r["differences"]
        added = f" (B adds {', '.join(r['added'])})" if r["added"] else ""
        lines.append(f"{run:<40} {'identical' if not diffs else f'{len(diffs)} differences'}{added}")
        lines += [f"    {d}" for d in diffs[:max_lines]] + ([f"    ... {len(diffs) - max_lines} more"]
                                                            if len(diffs) > max_lines else [])
    same = sum(1 for r in result.values() if not r["differences"])
    lines.append(f"{same} of {len(result)} runs identical (timings left out: {', '.join(sorted(TIMING_KEYS))})")
    return "\n".join(lines)
