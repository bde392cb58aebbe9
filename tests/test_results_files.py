"""Results a script can trust: exit codes, one JSON document on stdout, every seed counted, stale results refused,
resume, shards merged into the whole, provenance in every results file. Stand-in task runners (in this process,
``--jobs 1``) make the outcomes known in advance."""

from __future__ import annotations

import json

import pytest

from g1_stack import runner
from g1_stack.cli import main
from g1_stack.report import load_rows

SCN = "scenarios/walk_velocity.yaml"


@pytest.fixture
def fake_walk(monkeypatch):
    """A walk task runner: seed 3 fails its criterion, seeds in ``raising`` raise; it writes its metrics.json
    through the episode's writer path (atomic, with provenance) like every real task."""
    calls, raising = [], set()

    def fake(scn, seed, out_dir, **kw):
        calls.append(seed)
        if seed in raising:
            raise RuntimeError(f"seed {seed} broke")
        m = {"seed": seed, "success": seed != 3, "fell": False, "vel_tracking_rms": 0.01 * seed,
             "scenario": scn.name, "provenance": runner.provenance(scn)}
        if out_dir is not None:
            runner.atomic.write_json(out_dir / "metrics.json", m)
        return m

    monkeypatch.setitem(runner.TASK_RUNNERS, "walk", fake)
    return calls, raising


def _validate(out, seeds, *extra):
    return main(["validate", SCN, "--seeds", seeds, "--out", str(out), "--jobs", "1", *extra])


def test_validate_exits_1_below_fail_under_and_when_any_seed_fails_without_it(tmp_path, fake_walk):
    assert _validate(tmp_path / "a", "0:10", "--fail-under", "0.9") == 0  # 9 of 10
    assert _validate(tmp_path / "b", "0:10", "--fail-under", "0.95") == 1
    assert _validate(tmp_path / "c", "0:10") == 1  # seed 3 failed
    assert _validate(tmp_path / "d", "4:6") == 0
    assert _validate(tmp_path / "e", "0:2", "--fail-under", "1.5") == 2


def test_json_puts_one_document_on_stdout_and_the_rest_on_stderr(tmp_path, fake_walk, capfd):
    assert _validate(tmp_path / "v", "0:3", "--json", "--fail-under", "0") == 0
    out, err = capfd.readouterr()
    s = json.loads(out)  # the whole of stdout is one document
    assert s["n"] == 3 and s["seed_list"] == [0, 1, 2] and s["complete"] is True
    assert "wrote" in err and "validate walk_velocity" in err  # the progress bar and the file note
    assert main(["report", str(tmp_path / "v"), "--json"]) == 0
    rows = json.loads(capfd.readouterr().out)
    assert rows[0]["n"] == 3


def test_a_stale_out_is_refused_then_resumed_or_forced(tmp_path, fake_walk, capsys):
    calls, _ = fake_walk
    out = tmp_path / "v"
    assert _validate(out, "0:4", "--fail-under", "0") == 0
    assert _validate(out, "0:4", "--fail-under", "0") == 2
    err = capsys.readouterr().err
    assert "holds an earlier run's results" in err and "--resume" in err and "--force" in err
    n = len(calls)
    assert _validate(out, "0:6", "--resume", "--fail-under", "0") == 0
    assert calls[n:] == [4, 5]  # the finished seeds kept
    s = json.loads((out / "summary.json").read_text())
    assert s["n"] == 6 and s["resumed_seeds"] == [0, 1, 2, 3]
    assert _validate(out, "0:2", "--resume", "--set", "walking.gait.single_support_s=0.5") == 2  # another scenario
    assert "another scenario" in capsys.readouterr().err
    assert _validate(out, "0:2", "--force") == 0
    assert sorted(p.name for p in out.glob("seed_*")) == ["seed_0", "seed_1"]


def test_report_counts_a_raised_seed_as_a_failure_and_leaves_stale_seeds_out(tmp_path, fake_walk):
    """A folder that an earlier run left seeds 0-5 in, then a resumed run of seeds 0-2 whose seed 1 raises (its old
    metrics.json said success): the report has n=3, seed 1 failed with its error, seeds 3-5 noted and not counted."""
    _, raising = fake_walk
    out = tmp_path / "v"
    assert _validate(out, "0:6", "--fail-under", "0") == 0
    s = json.loads((out / "summary.json").read_text())
    s["seed_list"] = [0, 1, 2]
    (out / "summary.json").write_text(json.dumps(s))
    (out / "seed_1" / "metrics.json").unlink()  # as if seed 1 had not finished: resume runs it again
    raising.add(1)
    assert _validate(out, "0:3", "--resume") == 1  # a seed raised
    rows, notes = load_rows(out)
    assert [r["seed"] for r in rows] == [0, 1, 2]
    assert rows[1]["success"] is False and "seed 1 broke" in rows[1]["error"]
    assert notes == ["seed folders not part of this run, not counted: [3, 4, 5]"]
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "| 3 | 0.67 |" in text and "1 (raised: RuntimeError: seed 1 broke)" in text and "[3, 4, 5]" in text


def test_a_seed_that_raises_replaces_its_old_metrics(tmp_path, fake_walk):
    _, raising = fake_walk
    d = tmp_path / "seed_7"
    d.mkdir()
    (d / "metrics.json").write_text(json.dumps({"seed": 7, "success": True}))
    raising.add(7)
    row = runner._run_star((SCN, 7, str(d), None, False))
    assert row["success"] is False
    on_disk = json.loads((d / "metrics.json").read_text())
    assert on_disk["success"] is False and "seed 7 broke" in on_disk["error"] and "provenance" in on_disk
    assert "Traceback" in (d / "error.txt").read_text()


def _stats(s):
    drop = {"provenance", "shard", "merged_from", "resumed_seeds"}
    return {k: v for k, v in s.items() if k not in drop}


def test_shards_merged_equal_the_whole_run(tmp_path, fake_walk):
    assert _validate(tmp_path / "whole", "0:8", "--fail-under", "0") == 0
    for i in (0, 1):
        assert _validate(tmp_path / f"part{i}", "0:8", "--shard", f"{i}/2", "--fail-under", "0") == 0
    assert json.loads((tmp_path / "part1" / "summary.json").read_text())["seed_list"] == [1, 3, 5, 7]
    assert main(["merge", str(tmp_path / "part0"), str(tmp_path / "part1"), "--out", str(tmp_path / "merged")]) == 0
    whole = json.loads((tmp_path / "whole" / "summary.json").read_text())
    merged = json.loads((tmp_path / "merged" / "summary.json").read_text())
    assert _stats(merged) == _stats(whole)
    assert sorted(p.name for p in (tmp_path / "merged").glob("seed_*")) == [f"seed_{i}" for i in range(8)]
    assert main(["merge", str(tmp_path / "part0"), str(tmp_path / "part0"), "--out", str(tmp_path / "m2")]) == 2
    assert _validate(tmp_path / "x", "0:8", "--shard", "2/2") == 2


def test_results_files_carry_their_provenance(tmp_path, fake_walk):
    assert _validate(tmp_path / "v", "0:2", "--set", "walking.gait.single_support_s=0.5") == 0
    s = json.loads((tmp_path / "v" / "summary.json").read_text())
    p = s["provenance"]
    for key in ("git_commit", "git_dirty", "packages", "host", "started_utc", "planner_checkpoint", "scenario"):
        assert key in p, key
    assert p["overrides"] == ["walking.gait.single_support_s=0.5"]
    assert p["scenario"]["walking"]["gait"]["single_support_s"] == 0.5  # the resolved scenario, after --set
    import hashlib

    from planner.policy import DEFAULT_CHECKPOINT
    assert p["packages"]["mujoco"] and p["planner_checkpoint"]["path"] == str(DEFAULT_CHECKPOINT)
    assert p["planner_checkpoint"]["sha256"] == hashlib.sha256(DEFAULT_CHECKPOINT.read_bytes()).hexdigest()
    import subprocess
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert p["git_commit"] in (head, None)


@pytest.mark.slow
def test_ray_backend_gives_the_summary_of_the_local_pool(tmp_path):
    """Eight short real walks (in fresh worker processes, so no stand-in runner): Ray tasks on a local Ray cluster
    that validate starts and the spawned process pool write the same summary, timings left out."""
    pytest.importorskip("ray")
    short = ["--set", "commands=[{vx: 0.2, vy: 0.0, wz: 0.0, duration_s: 0.4}]",
             "--set", "walk.stand_before_s=0.2", "--set", "walk.stand_after_s=0.2", "--fail-under", "0"]
    assert main(["validate", SCN, "--seeds", "0:8", "--out", str(tmp_path / "pool2"), "--jobs", "2", *short]) == 0
    assert main(["validate", SCN, "--seeds", "0:8", "--out", str(tmp_path / "ray"), "--backend", "ray", *short]) == 0
    timing = {"real_time_factor", "wall_time_s"}

    def load(d):
        s = json.loads((tmp_path / d / "summary.json").read_text())
        return {k: v for k, v in _stats(s).items() if k not in timing}

    assert load("ray") == load("pool2")
    assert load("ray")["n"] == 8
