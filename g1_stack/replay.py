"""``g1-stack replay RUN``: a run's log (``runlog.npz``, from ``run --log`` or ``validate --log``) back in MuJoCo,
after the fact: a video (``--video``, the same camera and markers as the live ``--video``, frame for frame), the
interactive viewer (``--viewer``) or a rerun.io recording (``--rerun``). The scene is rebuilt from the resolved
scenario in the run's ``metrics.json``; the robot and the objects move as the log's ``qpos`` says."""

from __future__ import annotations

import json
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np


def load_run(run_dir: Path) -> tuple[object, int, dict, dict]:
    """(scenario, seed, run log arrays, metrics) of a run folder."""
    from .scenario import scenario_from_dict

    run_dir = Path(run_dir)
    log_path, m_path = run_dir / "runlog.npz", run_dir / "metrics.json"
    if not log_path.is_file():
        raise FileNotFoundError(f"{run_dir}: no runlog.npz; record the run with `g1-stack run ... --log`")
    if not m_path.is_file():
        raise FileNotFoundError(f"{run_dir}: no metrics.json beside runlog.npz")
    metrics = json.loads(m_path.read_text())
    resolved = (metrics.get("provenance") or {}).get("scenario")
    if resolved is None:
        raise ValueError(f"{m_path}: has no provenance.scenario (the resolved scenario the run was made from)")
    with np.load(log_path) as z:
        log = {k: z[k] for k in z.files}
    return scenario_from_dict(resolved), int(metrics["seed"]), log, metrics


def replay_world(scn, seed: int):
    from .sim.scene import generate_scene
    from .sim.world import build_world

    return build_world(generate_scene(scn.scene.kind, scn.scene.params_obj, seed))


def _markers_by_tick(log: dict) -> dict[int, list]:
    out: dict[int, list] = {}
    for i, tick in enumerate(log.get("marker_tick", [])):
        out.setdefault(int(tick), []).append((str(log["marker_name"][i]), log["marker_pos"][i], log["marker_rgba"][i],
                                              float(log["marker_radius"][i])))
    return out


def render_video(run_dir: Path, out: Path | None = None) -> Path:
    """The run's video from its log, with a progress bar; ``out`` defaults to RUN/replay.mp4."""
    from tqdm import tqdm

    from .sim.video import VideoRecorder

    scn, seed, log, _ = load_run(run_dir)
    world = replay_world(scn, seed)
    out = Path(out) if out else Path(run_dir) / "replay.mp4"
    rec = VideoRecorder(world.model, out, offset_m=log["video_offset"])
    marks = _markers_by_tick(log)
    state = SimpleNamespace(time=0.0, qpos=None)
    try:
        for k in tqdm(range(len(log["t_s"])), desc=f"replay {Path(run_dir).name}", unit="tick", mininterval=1.0):
            for name, pos, rgba, r in marks.get(k, ()):
                rec.mark(name, pos, rgba, r)
            state.time, state.qpos = float(log["t_s"][k]), log["qpos"][k]
            rec.maybe_capture(state)
    finally:
        rec.close()
    return out


def view(run_dir: Path, speed: float = 1.0) -> None:
    """The run in MuJoCo's interactive viewer at ``speed`` times real time (needs a display)."""
    import mujoco
    import mujoco.viewer

    scn, seed, log, _ = load_run(run_dir)
    world = replay_world(scn, seed)
    data = mujoco.MjData(world.model)
    try:
        viewer = mujoco.viewer.launch_passive(world.model, data)
    except Exception as e:  # no display, no GLFW
        raise RuntimeError(f"--viewer needs a display (DISPLAY set, GLFW working): {e}") from None
    t, wall0 = log["t_s"], time.perf_counter()
    with viewer:
        for k in range(len(t)):
            if not viewer.is_running():
                break
            data.qpos[:], data.time = log["qpos"][k], t[k]
            mujoco.mj_forward(world.model, data)
            viewer.sync()
            ahead = (t[k] - t[0]) / speed - (time.perf_counter() - wall0)
            if ahead > 0:
                time.sleep(ahead)
