"""The simulator's ground truth, typed: what metrics and labels read, and what a controller never does.

``SimTruth`` wraps the simulator's state (MuJoCo ``MjData``: in process, or mirrored from the DDS sim server) with
named accessors, so a task says ``truth.base_xy_yaw()`` instead of reaching into ``qpos``. A robot without a
simulator behind it (a real G1) has no ``SimTruth``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from models.g1 import constants as C
from models.g1.pregrasp import PALM_ABOVE_TABLE_M, STANDOFF_M, PreGraspTarget, pregrasp_pose

from .scene import Scene
from .world import World


def scene_pregrasp_target(scene: Scene, hand: str = "auto", standoff_m: float = STANDOFF_M,
                          palm_above_table_m: float = PALM_ABOVE_TABLE_M, robot_xy_yaw=None,
                          object_name: str | None = None) -> PreGraspTarget:
    """The pre-grasp pose of the scene's target object (or of ``object_name``) from its true pose, for a robot at
    ``robot_xy_yaw`` (default: the scene's start pose), above the highest table top."""
    obj = scene.item(scene.target if object_name is None else object_name)
    tables = scene.of_kind("table")
    top = max(t.top_z_m for t in tables) if tables else None
    return pregrasp_pose(obj.pos, obj.half_extent_xy_m(), scene.robot_start_xy_yaw if robot_xy_yaw is None
                         else robot_xy_yaw, hand, standoff_m, top, palm_above_table_m)


def object_reached(scene: Scene, palm_world: np.ndarray, hand: str, standoff_m: float = STANDOFF_M,
                   palm_above_table_m: float = PALM_ABOVE_TABLE_M, robot_xy_yaw=None) -> tuple[str, float]:
    """The object whose pre-grasp pose (with ``hand``) the palm at ``palm_world`` is nearest, and that distance [m]:
    which object of a cluttered table a reach went to."""
    best = min(((o.name, float(np.linalg.norm(np.asarray(palm_world, float) - scene_pregrasp_target(
        scene, hand, standoff_m, palm_above_table_m, robot_xy_yaw, o.name).p_world))) for o in scene.of_kind("object")),
        key=lambda nd: nd[1])
    return best[0], round(best[1], 5)


def yaw_of(qpos: np.ndarray) -> float:
    """Yaw [rad] of a free joint's quaternion (wxyz) at ``qpos[3:7]``."""
    w, x, y, z = qpos[3:7]
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


class SimTruth:
    """Ground truth of one simulated G1 and its scene. ``source`` has a ``data`` attribute (``MjData``) that may be
    refreshed between reads (the DDS backend mirrors the sim server's state there)."""

    def __init__(self, world: World, source):
        self.world = world
        self._source = source

    @property
    def data(self) -> mujoco.MjData:
        """The raw state, for monitors and renderers (cameras render what the robot's sensor would see)."""
        return self._source.data

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def base_xy(self) -> np.ndarray:
        """(2,) pelvis position in the world [m]."""
        return self.data.qpos[0:2].copy()

    def base_pos(self) -> np.ndarray:
        """(3,) pelvis position in the world [m]."""
        return self.data.qpos[0:3].copy()

    def yaw(self) -> float:
        return yaw_of(self.data.qpos)

    def base_xy_yaw(self) -> tuple[float, float, float]:
        return (float(self.data.qpos[0]), float(self.data.qpos[1]), self.yaw())

    def base_velocity_heading(self) -> list[float]:
        """[vx, vy] in the heading frame [m/s] and the yaw rate [rad/s]."""
        yaw = self.yaw()
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s], [s, c]])
        return [*(R.T @ self.data.qvel[0:2]), self.data.qvel[5]]

    def palm(self, hand: str) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) [m], rotation (3, 3)) of a palm site in the world."""
        sid = self.world.model.site(C.PALM_SITES[hand]).id
        return self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3).copy()

    def robot_qpos(self) -> list[float]:
        """The G1's qpos (MuJoCo order: free joint first, quaternion wxyz), without the scene's objects."""
        return [float(x) for x in self.data.qpos[:36]]

    def push(self, dv_mps) -> None:
        """A disturbance: an instant change of the base's linear velocity (world frame) [m/s]."""
        self.data.qvel[0:3] += np.asarray(dv_mps, float)
