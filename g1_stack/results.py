"""``g1-stack results``: the results table of the documentation, regenerated from the reporting seed sets.

The spec (``docs/results.yaml``) names each row: a scenario, its reporting seeds, optional ``--set`` overrides (the
baselines) and a label. Each row is a ``validate`` run into ``RUNS/<key>`` (kept: a row whose summary already holds
the same scenario, seeds and overrides is not run again unless ``rerun``); the table gives every success rate with
its 95 % interval (Wilson score) and the row's main error metric, and is written to ``docs/results.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from models.config import ConfigError, from_dict

from .report import table_row
from .run_folders import seeds_field

KEY_METRICS = ("hand_pos_error_m", "goal_error_m", "vel_tracking_rms", "yaw_rate_tracking_rms", "distance_m")


@dataclass
class ResultRow:
    key: str  # the run folder's name
    label: str
    scenario: str
    seeds: str  # A:B
    set: list[str] = field(default_factory=list)  # overrides (a baseline)


@dataclass
class ResultsSpec:
    rows: list[ResultRow]
    note: str = ""


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % for z = 1.96)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def load_spec(path: Path) -> ResultsSpec:
    try:
        return from_dict(ResultsSpec, yaml.safe_load(Path(path).read_text()), "")
    except ConfigError as e:
        raise ConfigError(f"{path}: {str(e).lstrip('.')}") from None


def _fresh(out: Path, row: ResultRow, seeds: list[int]) -> bool:
    s = out / "summary.json"
    if not s.is_file():
        return False
    old = json.loads(s.read_text())
    return (old.get("scenario") == row.scenario and old.get("seeds") == seeds_field(seeds)
            and old.get("overrides") == row.set)


def run_results(spec_path: Path, runs_dir: Path, out_md: Path, jobs: int | None = None, rerun: bool = False,
                only: list[str] | None = None, readme: Path | None = None) -> list[dict]:
    """Run (or reuse) every row of the spec, write the Markdown table (and into ``readme``'s results block); returns
    the rows."""
    from .eval_sets import require
    from .report import _rows
    from .runner import parse_seeds, validate

    spec = load_spec(spec_path)
    out_rows = []
    for row in spec.rows:
        out = Path(runs_dir) / row.key
        seeds = parse_seeds(row.seeds)
        require(seeds, "reporting", f"{spec_path}: row {row.key}")
        if (only is None or row.key in only) and (rerun or not _fresh(out, row, seeds)):
            validate(row.scenario, seeds, out, row.set, jobs, force=True)  # stale or --rerun: start again
        if not (out / "summary.json").is_file():
            continue
        metrics = _rows(out)
        t = table_row(row.key, metrics)
        ok = sum(bool(m.get("success")) for m in metrics)
        lo, hi = wilson_interval(ok, len(metrics))
        key = next((k for k in KEY_METRICS if metrics[0].get(k) is not None), None)
        vals = sorted(m[key] for m in metrics if m.get(key) is not None) if key else []
        out_rows.append({**t, "label": row.label, "row": row.key, "scenario_path": row.scenario, "seeds_spec": row.seeds,
                         "set": row.set,
                         "successes": ok, "ci95": [round(lo, 3), round(hi, 3)], "key_metric": key,
                         "key_median": vals[len(vals) // 2] if vals else None})
    table = _write(out_md, spec, out_rows, spec_path)
    if readme is not None and Path(readme).is_file():
        fill_readme(Path(readme), table, out_md)
    return out_rows


README_BEGIN, README_END = "<!-- results:", "<!-- /results -->"


def fill_readme(readme: Path, table: list[str], out_md: Path) -> bool:
    """Put the table between the README's results markers (a line starting ``<!-- results:`` and ``<!-- /results
    -->``); False where it has none."""
    lines = readme.read_text().split("\n")
    try:
        i = next(k for k, line in enumerate(lines) if line.startswith(README_BEGIN))
        j = next(k for k, line in enumerate(lines) if line.startswith(README_END) and k > i)
    except StopIteration:
        return False
    body = table + ["", f"Per-row details and how to rerun them: [{out_md}]({out_md})."]
    readme.write_text("\n".join(lines[: i + 1] + body + lines[j:]))
    return True


def _write(path: Path, spec: ResultsSpec, rows: list[dict], spec_path: Path) -> list[str]:
    """Write the results page; returns its table's lines."""
    table = ["| result | scenario | seeds | success [95 % CI] | falls | collision-free | median of |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        over = f" `--set {' '.join(r['set'])}`" if r["set"] else ""
        med = f"{r['key_metric']}: {r['key_median']:.3f}" if r["key_median"] is not None else "-"
        table.append(f"| {r['label']} | `{r['scenario_path']}`{over} | {r['seeds_spec']} | "
                     f"{r['successes']}/{r['n']} = {r['success_rate']:.2f} [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}] | "
                     f"{round(r['fall_rate'] * r['n'])} | {r['collision_free_rate']:.2f} | {med} |")
    lines = ["# Results", "", f"Generated by `g1-stack results --spec {spec_path}` from the reporting seed sets named "
             f"there. {spec.note}", "", *table, "",
             "Each row is `g1-stack validate SCENARIO --seeds A:B [--set ...]`; per-seed metrics and plots are in the "
             "runs folder (`g1-stack report RUNS/<row>`)."]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + "\n")
    return table
