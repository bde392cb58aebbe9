"""The pre-grasp pose: where a G1 palm goes before a grasp, as one rule for labels, targets and metrics.

The palm sits beside the object, facing it, ``standoff_m`` from its surface, fingers along the robot's heading. The
approach is horizontal and lateral in the robot's frame: the right hand approaches an object on the robot's right
from its right (+y of the heading frame), the left hand one on its left from its left. Palm frame (world): x along
the fingers, y the approach direction (the palm normal), z = x cross y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STANDOFF_M = 0.08  # palm centre to the object's surface along the approach axis
PALM_ABOVE_TABLE_M = 0.075  # lowest palm-centre height above the table top


@dataclass
class PreGraspTarget:
    hand: str  # "left" | "right"
    p_world: np.ndarray  # (3,) palm centre [m]
    R_world: np.ndarray  # (3, 3) palm frame: x along the fingers, y = approach (palm normal)
    approach_world: np.ndarray  # (3,) unit, horizontal


def heading_axes(heading_yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) unit vectors (3,) of the heading frame in the world."""
    fwd = np.array([np.cos(heading_yaw), np.sin(heading_yaw), 0.0])
    left = np.array([-np.sin(heading_yaw), np.cos(heading_yaw), 0.0])
    return fwd, left


def side_of(p, origin, heading_yaw: float) -> float:
    """+1 if ``p`` lies left of ``origin`` across the heading (or straight ahead), -1 if right: the object's side,
    and so the hand that approaches it (left for +1)."""
    c, s = np.cos(heading_yaw), np.sin(heading_yaw)
    left = np.array([-s, c])
    return 1.0 if float((np.asarray(p, float)[:2] - np.asarray(origin, float)[:2]) @ left) >= 0 else -1.0


def _pose(hand: str, p_palm: np.ndarray, heading_yaw: float) -> PreGraspTarget:
    fwd, left = heading_axes(heading_yaw)
    approach = left if hand == "right" else -left
    return PreGraspTarget(hand, p_palm, np.column_stack([fwd, approach, np.cross(fwd, approach)]), approach)


def pregrasp_pose(center_world, half_extent_xy_m: float, robot_xy_yaw, hand: str = "auto",
                  standoff_m: float = STANDOFF_M, table_top_z_m: float | None = None,
                  palm_above_table_m: float = PALM_ABOVE_TABLE_M) -> PreGraspTarget:
    """The pre-grasp pose for an object at ``center_world`` (3,) [m] whose horizontal half extent is
    ``half_extent_xy_m``, seen by a robot at ``robot_xy_yaw`` (x, y [m], yaw [rad]); ``hand`` "auto" takes the hand
    on the object's side. With a table top at ``table_top_z_m`` the palm centre stays ``palm_above_table_m`` above it."""
    c = np.array(center_world, dtype=float)
    x, y, yaw = robot_xy_yaw
    _, left = heading_axes(yaw)
    if hand == "auto":
        hand = "right" if float((c[:2] - np.array((x, y))) @ left[:2]) < 0 else "left"
    approach = left if hand == "right" else -left
    p = c - approach * (half_extent_xy_m + standoff_m)
    if table_top_z_m is not None:
        p[2] = max(p[2], table_top_z_m + palm_above_table_m)
    return _pose(hand, p, yaw)


def pose_from_surface_point(p_surface, viewer_pos, heading_yaw: float, standoff_m: float = STANDOFF_M
                            ) -> PreGraspTarget:
    """The pre-grasp pose for an approach point on the object's surface (3,) [m]: the hand on the object's side (seen
    from ``viewer_pos`` across the heading), the palm ``standoff_m`` back along the lateral approach."""
    hand = "left" if side_of(p_surface, viewer_pos, heading_yaw) > 0 else "right"
    _, left = heading_axes(heading_yaw)
    approach = left if hand == "right" else -left
    return _pose(hand, np.asarray(p_surface, float) - standoff_m * approach, heading_yaw)


def camera_heading_yaw(T_world_cam: np.ndarray) -> float:
    """The heading [rad] whose left axis is the camera's -x projected on the floor (MuJoCo camera: x points right)."""
    x = T_world_cam[:3, 0]
    return float(np.arctan2(x[0], -x[1]))
