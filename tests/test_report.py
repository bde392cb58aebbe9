"""``g1-stack report``: the table's rates are the counts over the seeds' metrics."""

from __future__ import annotations

import json

from g1_stack.report import report


def _write(d, seed, **m):
    p = d / f"seed_{seed}"
    p.mkdir(parents=True)
    (p / "metrics.json").write_text(json.dumps({"seed": seed, "scenario": "goal_nav", **m}))


def test_report_rates_and_baseline_rows(tmp_path):
    a, b = tmp_path / "planner", tmp_path / "straight"
    _write(a, 0, success=True, collisions=0, fell=False, goal_error_m=0.2, min_clearance_m=0.3)
    _write(a, 1, success=False, collisions=2, fell=False, goal_error_m=0.6, min_clearance_m=0.0)
    _write(a, 2, success=False, collisions=0, fell=True, goal_error_m=0.9, min_clearance_m=0.1)
    _write(b, 0, success=True, collisions=0, fell=False, goal_error_m=0.1, min_clearance_m=0.2)
    path = report([a, b], tmp_path)
    rows = json.loads((tmp_path / "report.json").read_text())
    assert rows[0]["success_rate"] == 1 / 3 and rows[0]["collision_free_rate"] == 2 / 3
    assert rows[0]["fall_rate"] == 1 / 3 and abs(rows[0]["error_median"] - 0.6) < 1e-12
    assert rows[1]["n"] == 1 and rows[1]["success_rate"] == 1.0
    text = path.read_text()
    assert "| planner | goal_nav | 0-2 | 3 | 0.33 |" in text and "1 (2 collision(s))" in text and "2 (fell)" in text
    assert (tmp_path / "errors.png").is_file()


def test_runs_with_the_same_folder_name_are_told_apart_by_their_parent(tmp_path):
    a, b = tmp_path / "set1" / "goal_nav", tmp_path / "set2" / "goal_nav"
    _write(a, 1000, success=True, collisions=0, fell=False, goal_error_m=0.1, min_clearance_m=0.3)
    _write(b, 2000, success=False, collisions=0, fell=False, goal_error_m=0.7, min_clearance_m=0.3)
    text = report([a, b], tmp_path).read_text()
    assert "| set1/goal_nav | goal_nav | 1000-1000 | 1 | 1.00 |" in text
    assert "| set2/goal_nav | goal_nav | 2000-2000 | 1 | 0.00 |" in text
