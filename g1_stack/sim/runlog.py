"""The run log (``runlog.npz``, written with ``--log``): everything needed to replay, re-render or inspect a run
after the fact, at the control rate. Arrays, all in one npz (``docs/runlog.md`` has the schema):

    t_s            (T,)          robot time after each control tick [s]
    qpos, qvel     (T, nq/nv)    the simulator's state after the tick (truth; for replay and plots only)
    state_q, state_dq, state_tau (T, 29)   LowState motor q [rad], dq [rad/s], tau_est [N m] read at the tick
    state_quat (T, 4), state_gyro (T, 3), state_acc (T, 3)   LowState IMU (wxyz, rad/s, m/s^2)
    cmd_q, cmd_dq, cmd_tau, cmd_kp, cmd_kd (T, 29)          the LowCmd written at the tick
    frame_t_s (F,), frame_rgb (F, H, W, 3), frame_camera (F,)   head-camera images as the controllers rendered
                                                               them (the planner's rate), each with its time
    marker_tick, marker_name, marker_pos, marker_rgba, marker_radius   the video's target/goal markers and the tick
                                                                       each was set on
    video_offset   (3,)          where the video camera looks, from the pelvis [m]
    trace_*        the task's own trace arrays (plans, path, reach), as in trace.npz
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.g1.constants import NUM_MOTORS

from .. import atomic

SCHEMA_VERSION = 1


class RunLog:
    def __init__(self, video_offset_m=(0.0, 0.0, 0.0)):
        self.ticks: dict[str, list] = {k: [] for k in ("t_s", "qpos", "qvel", "state_q", "state_dq", "state_tau",
                                                       "state_quat", "state_gyro", "state_acc", "cmd_q", "cmd_dq",
                                                       "cmd_tau", "cmd_kp", "cmd_kd")}
        self.frames: list[tuple[float, str, np.ndarray]] = []
        self.markers: list[tuple[int, str, np.ndarray, np.ndarray, float]] = []
        self.video_offset = np.asarray(video_offset_m, float)

    def tick(self, t_after: float, state, cmd, data) -> None:
        n, tk, ms, mc, imu = NUM_MOTORS, self.ticks, state.motor_state, cmd.motor_cmd, state.imu_state
        tk["t_s"].append(t_after)
        tk["qpos"].append(data.qpos.copy() if data is not None else np.zeros(0))
        tk["qvel"].append(data.qvel.copy() if data is not None else np.zeros(0))
        for key, arr in (("state_q", ms.q), ("state_dq", ms.dq), ("state_tau", ms.tau_est), ("cmd_q", mc.q),
                         ("cmd_dq", mc.dq), ("cmd_tau", mc.tau), ("cmd_kp", mc.kp), ("cmd_kd", mc.kd)):
            tk[key].append(np.array(arr[:n], np.float32))
        tk["state_quat"].append(np.array(imu.quaternion, np.float32))
        tk["state_gyro"].append(np.array(imu.gyroscope, np.float32))
        tk["state_acc"].append(np.array(imu.accelerometer, np.float32))

    def frame(self, t: float, camera: str, rgb: np.ndarray) -> None:
        self.frames.append((t, camera, np.asarray(rgb, np.uint8).copy()))

    def marker(self, name: str, pos, rgba, radius_m: float) -> None:
        """Set on the tick being logged next (markers are set in a tick's command, drawn after its physics)."""
        self.markers.append((len(self.ticks["t_s"]), name, np.asarray(pos, float), np.asarray(rgba, np.float32),
                             float(radius_m)))

    def save(self, path: Path, trace: dict | None = None) -> None:
        arrays = {k: np.asarray(v) for k, v in self.ticks.items()}
        same = [f for f in self.frames if f[2].shape == self.frames[0][2].shape] if self.frames else []
        arrays.update(frame_t_s=np.array([f[0] for f in same]), frame_camera=np.array([f[1] for f in same], dtype=str),
                      frame_rgb=np.stack([f[2] for f in same]) if same else np.zeros((0, 0, 0, 3), np.uint8))
        arrays.update(marker_tick=np.array([m[0] for m in self.markers], int),
                      marker_name=np.array([m[1] for m in self.markers], dtype=str),
                      marker_pos=np.array([m[2] for m in self.markers]).reshape(-1, 3),
                      marker_rgba=np.array([m[3] for m in self.markers]).reshape(-1, 4),
                      marker_radius=np.array([m[4] for m in self.markers]),
                      video_offset=self.video_offset, schema_version=np.array(SCHEMA_VERSION))
        for k, v in (trace or {}).items():
            arrays[f"trace_{k}"] = np.asarray(v)
        with atomic.replacing(path, ".npz") as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
