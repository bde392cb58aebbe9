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
    from .sim.world import build_world

    return build_world(scn.scene.build(seed))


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


def export_rerun(run_dir: Path, out: Path | None = None, fps: float = 25.0) -> Path:
    """A rerun.io recording (``.rrd``, open it with ``rerun FILE``) of the run: the robot's bodies and links in 3D at
    ``fps``, the base's path, the head camera's frames, the planner's goals and the video's markers, on one
    ``robot_time`` timeline. Needs ``pip install 'g1-stack[rerun]'``."""
    import mujoco

    try:
        import rerun as rr
    except ImportError:
        raise ValueError("--rerun: rerun-sdk is not installed (pip install 'g1-stack[rerun]')") from None

    scn, seed, log, metrics = load_run(run_dir)
    model = replay_world(scn, seed).model
    out = Path(out) if out else Path(run_dir) / "replay.rrd"
    rec = rr.RecordingStream("g1-stack", recording_id=f"{metrics.get('scenario')}-seed{seed}")
    rr.save(str(out), recording=rec)
    data = mujoco.MjData(model)
    parents = model.body_parentid
    links = [(b, int(parents[b])) for b in range(1, model.nbody) if parents[b] != 0]
    t = log["t_s"]
    rr.log("world/base_path", rr.LineStrips3D([log["qpos"][:, 0:3]]), static=True, recording=rec)
    next_t = 0.0
    for k in range(len(t)):  # the video's frame times: one pose each
        if t[k] + 1e-9 < next_t:
            continue
        next_t += 1.0 / fps
        rr.set_time("robot_time", duration=float(t[k]), recording=rec)
        data.qpos[:] = log["qpos"][k]
        mujoco.mj_kinematics(model, data)
        rr.log("world/robot/bodies", rr.Points3D(data.xpos[1:], radii=0.02), recording=rec)
        rr.log("world/robot/links", rr.LineStrips3D([[data.xpos[a], data.xpos[b]] for a, b in links]), recording=rec)
    for ft, rgb in zip(log.get("frame_t_s", []), log.get("frame_rgb", [])):
        rr.set_time("robot_time", duration=float(ft), recording=rec)
        rr.log("camera/rgb", rr.Image(rgb), recording=rec)
    plans = log.get("trace_plans")
    if plans is not None and plans.ndim == 2 and plans.shape[1] >= 3:  # (t, goal x, goal y, ...) per plan
        for row in plans:
            rr.set_time("robot_time", duration=float(row[0]), recording=rec)
            rr.log("world/plan/goal", rr.Points3D([[row[1], row[2], 0.0]], radii=0.05, colors=[[0, 200, 0]]),
                   recording=rec)
    for i, tick in enumerate(log.get("marker_tick", [])):
        rr.set_time("robot_time", duration=float(t[min(int(tick), len(t) - 1)]), recording=rec)
        rgba = (np.asarray(log["marker_rgba"][i]) * 255).astype(np.uint8)
        rr.log(f"world/markers/{str(log['marker_name'][i]).replace(' ', '_')}",
               rr.Points3D([log["marker_pos"][i]], radii=float(log["marker_radius"][i]), colors=[rgba]), recording=rec)
    rec.flush()
    rr.disconnect(recording=rec)
    return out
