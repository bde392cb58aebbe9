"""One closed-loop episode, the frame every task runs in.

``Episode`` (a context manager) owns the world, the robot behind its safety layer, the ground-truth monitors
(``SimTruth``, contacts), the head cameras, the video recorder and viewer, the clock and the metrics writer. A task
is a list of ``Phase`` objects that ``Episode.run`` steps in order at the control rate, each handing over to the
next within the same tick:

    before:     LowState -> first phase's start
    every tick: pushes (simulator disturbances) -> LowState -> phase.command -> LowCmd -> robot
                -> physics -> contacts -> (every metrics_dt_s) samplers, phase.sample -> video
                -> fall? phase.after_tick?

Phases see the robot only through LowState and their controllers' estimates; ``ep.truth`` (None on a robot without
a simulator) is for their metrics.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from models.config import to_dict
from models.g1.messages import LowCmd, LowState

from .. import atomic
from ..provenance import now_utc, provenance
from ..robot.factory import RobotOptions, make_robot
from ..sim.monitors import ClearanceMonitor, ContactMonitor
from ..sim.perturb import perturb_world
from ..sim.runlog import RunLog
from ..sim.scene import Scene
from ..sim.truth import SimTruth
from ..sim.world import World, build_world


class Phase:
    """One stage of a task. ``command`` returns the tick's LowCmd, or None when the phase is over: then ``handover``
    True starts the next phase in the same tick, False ends the episode with ``status``."""

    name = "phase"
    status: str | None = None
    handover = False

    def start(self, ep: "Episode", state: LowState, t: float) -> None:
        """Called once, on the tick the phase takes over (``state``: that tick's LowState)."""

    def command(self, ep: "Episode", state: LowState, t: float) -> LowCmd | None:
        raise NotImplementedError

    def sample(self, ep: "Episode", t: float) -> None:
        """Every ``sim.metrics_dt_s`` while active, after physics (``t``: the tick's time before it)."""

    def after_tick(self, ep: "Episode", t: float) -> str | None:
        """After physics: a status ends the episode (e.g. "reached")."""
        return None

    def close(self) -> None:
        """When the episode's loop ends, however it ends."""


class Episode:
    """Build with the scenario and run options; ``scene``: a scene the task already generated (and adjusted, e.g. the
    start pose toward a goal), else it is generated from the scenario and seed."""

    def __init__(self, scn, seed: int, out_dir: Path | None = None, video: bool = False, viewer: bool = False,
                 robot_opts: RobotOptions | None = None, scene: Scene | None = None, video_offset_m=(0.0, 0.0, 0.0),
                 log: bool = False):
        self.wall0 = time.perf_counter()
        self.started_utc = now_utc()
        self.scn, self.seed = scn, seed
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.video, self.viewer_wanted = video, viewer
        self.robot_opts = robot_opts or RobotOptions()
        self.scene = scene if scene is not None else scn.scene.build(seed)
        sensors = scn.sim.sensors
        self.sim_sensors = dataclasses.replace(sensors, seed=sensors.seed + seed)  # each run its own sensor noise
        self.video_offset = np.asarray(video_offset_m, float)
        self.runlog = RunLog(self.video_offset) if log and self.out_dir is not None else None
        self.dt = scn.sim.control_dt_s
        self.pushes: list = []
        self._cameras: list = []
        self._plan_world: World | None = None

    # -- the frame ----------------------------------------------------------------------

    def __enter__(self) -> "Episode":
        self.world = build_world(self.scene)
        perturb = self.scn.sim.perturb
        if perturb.active and self.robot_opts.backend != "sim":
            raise ValueError("sim.perturb: perturbs the in-process simulator only (--robot sim)")
        self.perturbed = perturb_world(self.world, perturb, self.seed) if perturb.active else None
        self.robot = make_robot(self.world, self.robot_opts, self.scn.safety, sim_sensors=self.sim_sensors,
                                sim_perturb=perturb if perturb.active else None)
        self.backend = getattr(self.robot, "robot", self.robot)  # the robot behind the safety layer
        # a simulator behind the robot (in process, or the DDS sim server's mirrored state); a real G1 has none
        self.truth = SimTruth(self.world, self.backend) if hasattr(self.backend, "data") else None
        self.contacts = ContactMonitor(self.world)
        self.recorder = None
        if self.video and self.out_dir is not None:
            from ..sim.video import VideoRecorder
            self.recorder = VideoRecorder(self.world.model, self.out_dir / "video.mp4", offset_m=self.video_offset)
        self.view = _open_viewer(self.world.model, self.truth_data()) if self.viewer_wanted else None
        self.k = 0
        self.loop_wall = 0.0
        self.status: str | None = None
        return self

    def __exit__(self, *exc) -> None:
        if self.recorder is not None:
            self.recorder.close()
        if self.view is not None:
            self.view.close()
        for cam in self._cameras:
            cam.close()

    @property
    def sim_clock(self) -> bool:
        """Robot time waits for the controller (the in-process simulator), so planning in line is deterministic."""
        return self.robot_opts.backend == "sim"

    @property
    def time_s(self) -> float:
        return self.robot.time_s

    def truth_data(self):
        """The simulator's state now (``MjData``), or None where the robot has none."""
        return self.truth.data if self.truth is not None else None

    def start_pose(self) -> tuple[float, float, float]:
        """Where the robot starts (x, y, yaw): a robot over DDS says where it is (its odometry); the in-process
        simulator starts at the scene's pose."""
        start = getattr(self.backend, "start_xy_yaw", None)
        return start(self.scene.robot_start_xy_yaw) if callable(start) else self.scene.robot_start_xy_yaw

    @property
    def plan_world(self) -> World:
        """The controller's model of the scene: the robot with the objects static (kinematics, IK)."""
        if self._plan_world is None:
            self._plan_world = build_world(self.scene, static_objects=True)
        return self._plan_world

    def camera(self, size_px: int | None = None):
        """A head camera on this world (closed with the episode); ``size_px``: a square image of that size."""
        from ..sim.camera import HeadCamera
        size = {} if size_px is None else {"width": size_px, "height": size_px}
        cam = HeadCamera(self.world.model, **size, appearance=self.scene.appearance, seed=self.seed + len(self._cameras))
        if self.runlog is not None:
            cam.on_frame = lambda rgb, log=self.runlog: log.frame(self.time_s, cam.camera, rgb)
        self._cameras.append(cam)
        return cam

    def clearance(self, robot_geoms=None, kinds: tuple[str, ...] = ("table", "object"), max_m: float = 0.5):
        """A clearance monitor (ground truth, metrics only): robot geoms (default the arms) to scene items of ``kinds``."""
        return ClearanceMonitor(self.world, max_m, robot_geoms, kinds)

    def obstacle_clearance(self):
        """Any robot geom to obstacles, walls and tables, up to 1 m."""
        return self.clearance(self.world.robot_geoms, ("obstacle", "wall", "table"), 1.0)

    # -- the loop -----------------------------------------------------------------------

    def run(self, phases: list[Phase], t_limit_s: float, timeout_status: str | None = None,
            samplers=()) -> str | None:
        """Step ``phases`` until one ends the episode, the robot falls, or robot time reaches ``t_limit_s``
        (``timeout_status``); ``samplers``: callables (episode, t) logging over the whole episode every
        ``sim.metrics_dt_s``, before the active phase's ``sample``. Returns the status."""
        n_metrics = max(1, int(round(self.scn.sim.metrics_dt_s / self.dt)))
        pushes = sorted(self.pushes, key=lambda p: p.t_s)
        try:
            status = self._loop(phases, t_limit_s, timeout_status, samplers, n_metrics, pushes)
        finally:
            for p in phases:
                p.close()
        self.status = status
        return status

    def _loop(self, phases, t_limit_s, status, samplers, n_metrics, pushes) -> str | None:
        i, phase = 0, phases[0]
        phase.start(self, self.robot.read(), self.robot.time_s)
        self.phase_times = {phase.name: self.robot.time_s}
        while self.robot.time_s < t_limit_s - 1e-9:
            tl = time.perf_counter()
            t = self.robot.time_s
            while pushes and t >= pushes[0].t_s:
                self.truth.push(pushes.pop(0).dv_mps)
            state = self.robot.read()
            cmd = phase.command(self, state, t)
            while cmd is None and phase.handover and i + 1 < len(phases):
                i, phase = i + 1, phases[i + 1]
                phase.start(self, state, t)
                self.phase_times[phase.name] = t
                cmd = phase.command(self, state, t)
            if cmd is None:
                status = phase.status
                break
            self.robot.write(cmd)
            self.robot.advance(self.dt)
            data = self.truth_data()
            if self.runlog is not None:
                self.runlog.tick(self.robot.time_s, state, cmd, data)
            if data is not None:
                self.contacts.update(data)
            if self.k % n_metrics == 0:
                for sampler in samplers:
                    sampler(self, t)
                phase.sample(self, t)
            self.loop_wall += time.perf_counter() - tl
            if self.recorder is not None and data is not None:
                self.recorder.maybe_capture(data)
            if self.view is not None:
                self.view.sync()
            self.k += 1
            if self.contacts.fell:
                status = "fell"
                break
            end = phase.after_tick(self, t)
            if end is not None:
                status = end
                break
        return status

    def mark(self, name: str, pos, rgba=(0.1, 0.9, 0.2, 0.8), radius_m: float = 0.02) -> None:
        """Mark a point (a target, a goal) in the video (and the run log, for replays); nothing else sees it."""
        if pos is None:
            return
        if self.recorder is not None:
            self.recorder.mark(name, pos, rgba, radius_m)
        if self.runlog is not None:
            self.runlog.marker(name, pos, rgba, radius_m)

    # -- metrics ------------------------------------------------------------------------

    def common_metrics(self) -> dict:
        """The keys every task reports."""
        sim_t = self.robot.time_s
        return {
            "scenario": self.scn.name, "task": self.scn.task, "seed": self.seed,
            "fell": bool(self.contacts.fell), "fall_time_s": self.contacts.fall_time_s,
            "max_tilt_rad": round(self.contacts.max_tilt_rad, 4),
            "real_time_factor": round(sim_t / max(self.loop_wall, 1e-9), 3),
            "wall_time_s": round(time.perf_counter() - self.wall0, 3), "sim_time_s": round(sim_t, 3),
            "rejected_cmds": getattr(self.backend, "rejected_cmds", 0),
            "torque_clamp_steps": getattr(self.backend, "clamp_steps", 0),
            "robot_backend": self.robot_opts.backend,
            "safety": self.robot.report() if hasattr(self.robot, "report") else None,
            "safety_config": to_dict(self.scn.safety),
            "perturbation": None if self.perturbed is None else {**to_dict(self.scn.sim.perturb), **self.perturbed},
            "collision_events": [e.as_dict() for e in self.contacts.events[:20]],
            "ground_truth": self.truth_data() is not None,  # False: errors are the controller's own estimates (a real robot)
        }

    def write(self, metrics: dict, arrays: dict | None = None, trace_npy: np.ndarray | None = None) -> None:
        """``metrics.json`` (with its provenance) and the trace (``trace.npz`` of ``arrays``, or ``trace.npy``) in the
        run folder, each written whole (the trace first: a folder with a metrics.json is a finished run)."""
        if self.out_dir is None:
            return
        if arrays is not None:
            atomic.savez(self.out_dir / "trace.npz", **arrays)
        if self.runlog is not None:
            self.runlog.save(self.out_dir / "runlog.npz", arrays)
        if trace_npy is not None:
            atomic.save_npy(self.out_dir / "trace.npy", trace_npy)
        metrics["provenance"] = provenance(self.scn, self.started_utc)
        atomic.write_json(self.out_dir / "metrics.json", metrics)


def _open_viewer(model, data):
    try:
        import mujoco.viewer
        return mujoco.viewer.launch_passive(model, data)
    except Exception as e:  # no display, no GLFW
        raise RuntimeError(f"--viewer needs a display (DISPLAY set, GLFW working): {e}") from None
