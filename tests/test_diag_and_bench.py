"""``g1-stack diag walking`` and the walking bench's sweep rungs: what they write matches the run they make."""

import csv
import json

import numpy as np
import pytest

from g1_stack.cli import main


def test_diag_walking_records_every_tick_and_a_row_per_touchdown(tmp_path):
    """A 2.5 s walk: diag.npz holds one row per control tick (the episode's ticks), steps.csv one row per touchdown
    (as many as the walker counted steps, less a swing still in the air), the step as taken is within a few cm of the
    step as planned, and the printed table names its columns."""
    scn = tmp_path / "short.yaml"
    scn.write_text("task: walk\nscene: {kind: flat}\ncommands: [{vx: 0.25, vy: 0, wz: 0, duration_s: 2.5}]\n"
                   "walk: {stand_before_s: 0.5, stand_after_s: 1.0}\n")
    out = tmp_path / "diag"
    assert main(["diag", "walking", str(scn), "--out", str(out)]) == 0
    d = np.load(out / "diag.npz")
    m = json.loads((out / "metrics.json").read_text())
    assert len(d["t"]) == round(m["sim_time_s"] / 0.002) and np.all(np.diff(d["t"]) > 0)
    assert set(np.unique(d["phase"])) == {0, 1, 2}
    assert d["cop"].shape == d["zmp_ref"].shape == (len(d["t"]), 2)
    rows = list(csv.DictReader(open(out / "steps.csv")))
    assert 4 <= len(rows) <= m["steps"]
    assert max(float(r["landing_error_m"]) for r in rows) < 0.05
    assert all(r["side"] in ("left", "right") for r in rows)
    assert (out / "diag.png").stat().st_size > 10_000


def test_diag_walking_refuses_a_scenario_that_is_not_a_walk(capsys):
    assert main(["diag", "walking", "scenarios/walk_path.yaml", "--out", "/tmp/never"]) == 2
    assert "it needs task: walk" in capsys.readouterr().err


def test_walking_bench_push_sweep_counts_its_cases(tmp_path, monkeypatch):
    """One push time (four directions) at a push every walker survives: four cases, all survived, none listed."""
    # (the sweep's own cases: 36 pushes of 0.5 m/s over two steps, walking 0.3 m/s: `g1-stack bench walking --rungs
    # push_sweep`)
    from g1_stack.bench import walking as W

    monkeypatch.setattr(W, "PUSH_SWEEP", {"vx": 0.2, "dv": 0.1, "phases": 1, "t0": 2.5, "span_s": 0.9, "walk_s": 2.0,
                                          "after_s": 0.5})
    res = W.run_walking_bench(tmp_path, rungs=("push_sweep",), jobs=1)
    p = res["push_sweep"]
    assert p["cases"] == 4 and p["survived"] == 4 and p["fell"] == []
    assert res["runs"] == 4 and "push sweep: 0.1 m/s walking 0.2 m/s, survived 4 of 4" in W.format_walking_bench(res)
    with pytest.raises(ValueError, match="--rungs 'sprint'"):
        W.run_walking_bench(tmp_path, rungs=("sprint",))
