"""A logged run replays: the video rendered after the fact from runlog.npz is the live --video frame for frame, and
the log holds what the robot was sent and what it reported, at the control rate."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from g1_stack.cli import main


def _frames(path):
    import imageio.v2 as imageio

    with imageio.get_reader(str(path)) as r:
        return np.stack([f for f in r])


@pytest.mark.slow
def test_replay_renders_the_live_video_frame_for_frame(tmp_path):
    out = tmp_path / "run"
    main(["run", "pregrasp_table", "--seed", "0", "--out", str(out), "--video", "--log",
          "--set", "reach.max_duration_s=1.0"])
    m = json.loads((out / "metrics.json").read_text())
    with np.load(out / "runlog.npz") as z:
        log = {k: z[k] for k in z.files}
    n = len(log["t_s"])
    assert n == round(m["sim_time_s"] / 0.002) and np.allclose(np.diff(log["t_s"]), 0.002)
    assert log["qpos"].shape == (n, 7 + 29 + log["qpos"].shape[1] - 36) and log["cmd_kp"].shape == (n, 29)
    assert np.all(np.isfinite(log["state_q"])) and log["cmd_kp"].max() > 0
    assert list(log["marker_name"]) == ["pre-grasp target", "commanded target"]  # drawn in the video
    assert main(["replay", str(out), "--video", str(tmp_path / "replay.mp4")]) == 0
    live, replayed = _frames(out / "video.mp4"), _frames(tmp_path / "replay.mp4")
    assert len(live) == len(replayed) >= 20
    assert np.array_equal(live, replayed)
    pytest.importorskip("rerun")
    assert main(["replay", str(out), "--rerun", str(tmp_path / "run.rrd")]) == 0
    # rerun's own CLI reads the file back (a fresh HOME: its first-run state, which sends nothing)
    cli = [str(Path(sys.executable).parent / "rerun"), "rrd"]
    env = {**os.environ, "HOME": str(tmp_path), "XDG_CONFIG_HOME": str(tmp_path / ".config")}
    v = subprocess.run([*cli, "verify", str(tmp_path / "run.rrd")], capture_output=True, text=True, env=env, timeout=120)
    assert v.returncode == 0 and "1 file verified without error" in v.stdout + v.stderr
    p = subprocess.run([*cli, "print", str(tmp_path / "run.rrd")], capture_output=True, text=True, env=env, timeout=120)
    bodies = [ln for ln in p.stdout.splitlines() if "/world/robot/bodies" in ln]
    assert bodies and f"with {len(live)} rows" in bodies[0]  # one robot pose per video frame


def test_replay_needs_a_log_and_says_how_to_make_one(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("{}")
    assert main(["replay", str(tmp_path), "--video"]) == 2
    assert "run ... --log" in capsys.readouterr().err
