"""Closed-loop pre-grasp reach, checked against an independent kinematics library: the palm
pose recomputed by Pinocchio from ``final_qpos`` and ``hand_frame`` in metrics.json."""

import json

import numpy as np
import pinocchio as pin
import pytest

from g1_stack.cli import main
from models.g1.assets import g1_xml_path


@pytest.mark.slow
def test_reach_succeeds_and_metrics_recompute_with_pinocchio(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "scenarios/pregrasp_table.yaml", "--seed", "1", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    for key in ("success", "fell", "collisions", "min_clearance_m", "hand_pos_error_m", "hand_ori_error_rad",
                "real_time_factor", "wall_time_s", "final_qpos", "hand_frame", "target_hand_pos_world_m"):
        assert key in m, key
    assert m["success"] and not m["fell"] and m["collisions"] == 0
    assert m["hand_pos_error_m"] <= 0.02 and m["hand_ori_error_rad"] <= 0.15
    # independent recomputation: Menagerie's g1.xml in Pinocchio, qpos converted from MuJoCo order
    model = pin.buildModelFromMJCF(str(g1_xml_path()))
    data = model.createData()
    qpos = np.array(m["final_qpos"])
    q = qpos.copy()
    q[3:7] = [qpos[4], qpos[5], qpos[6], qpos[3]]  # MuJoCo wxyz -> Pinocchio xyzw
    pin.framesForwardKinematics(model, data, q)
    T = data.oMf[model.getFrameId(m["hand_frame"]["body"])]
    p = T.act(np.array(m["hand_frame"]["pos_in_body_m"]))
    err = np.linalg.norm(p - np.array(m["target_hand_pos_world_m"]))
    assert err == pytest.approx(m["hand_pos_error_m"], abs=1e-4)
    assert err <= 0.02


def test_unreachable_target_is_reported_not_silent(tmp_path, capfd):
    """A table far out of reach: the run ends without success and says why, exits 1, and with --json its stdout is
    one JSON document (the metrics, as metrics.json has them)."""
    out = tmp_path / "far"
    rc = main(["run", "scenarios/pregrasp_table.yaml", "--seed", "2", "--out", str(out), "--json",
               "--set", "scene.params.table_distance_m=[0.9, 0.9]", "--set", "reach.max_duration_s=3.0",
               "--set", "ik.max_iters=150"])
    assert rc == 1
    m = json.loads((out / "metrics.json").read_text())
    assert json.loads(capfd.readouterr().out) == m
    assert not m["success"] and not m["ik_reachable"]
    assert m["ik_reason"] in ("stalled", "max_iters", "com_outside_support")
    assert not m["fell"]


def test_validate_writes_per_seed_metrics_and_summary(tmp_path, capsys):
    out = tmp_path / "val"
    assert main(["validate", "scenarios/pregrasp_table.yaml", "--seeds", "4:6", "--out", str(out), "--jobs", "1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["n"] == 2 and 0.0 <= s["success_rate"] <= 1.0
    assert set(s["hand_pos_error_m"]) == {"mean", "median", "max"}
    assert (out / "seed_4" / "metrics.json").is_file() and (out / "seed_5" / "metrics.json").is_file()
    assert "success_rate" in capsys.readouterr().out


def test_cli_rejects_bad_seeds_and_bad_overrides(tmp_path, capsys):
    assert main(["validate", "scenarios/pregrasp_table.yaml", "--seeds", "5:2", "--out", str(tmp_path)]) == 2
    assert "selects no seed" in capsys.readouterr().err
    assert main(["run", "scenarios/pregrasp_table.yaml", "--out", str(tmp_path), "--set", "ik.bogus=1"]) == 2
    assert "ik: unknown field 'bogus'" in capsys.readouterr().err


def test_sweep_writes_csv_and_plot(tmp_path):
    import csv

    out = tmp_path / "sweep"
    assert main(["sweep", "scenarios/pregrasp_table.yaml", "--set", "pregrasp.standoff_m=0.08,0.3",
                 "--seeds", "0:1", "--out", str(out), "--jobs", "1"]) == 0
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [r["pregrasp.standoff_m"] for r in rows] == ["0.08", "0.3"]
    assert (out / "sweep.png").stat().st_size > 1000
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in rows)
