"""The reach's collision model from what the robot saw: the table and the objects on it as its pre-grasp looks (and
the depth stream) measured them, in the robot's own odometry frame, where its estimate and the target live (after
walking, that frame has drifted from the world by centimetres; a model from the true geometry would sit off by as
much)."""

from __future__ import annotations

import numpy as np

from control.locomotion.gait import rot
from models.g1.pregrasp import PALM_ABOVE_TABLE_M, side_of

from ..sim.scene import Scene, SceneGeom, SceneItem, make_table
from .tabletop import TableTop


# the perceived table and object around a pre-grasp approach point (see perceived_scene)
# approach points are at least the palm's height above the top (labels). A margin for the point's own height error
# does not fit: with the top 4.5 cm under the palm the hand's geoms cannot keep the IK's final clearance (the IK
# stalled 10 cm short on 7 of 10 development seeds)
TABLE_TOP_BELOW_POINT_M = PALM_ABOVE_TABLE_M
TABLE_EDGE_BEHIND_POINT_M = 0.12  # objects stand 0.06-0.12 m behind the edge: the edge is assumed at the nearest
OBJECT_RADIUS_M = 0.035


def perceived_scene(p_surface: np.ndarray, viewer_xy: np.ndarray, heading_yaw: float,
                    measured: TableTop | None = None) -> Scene:
    """A table and the object as the pre-grasp looks see them, facing ``heading_yaw``.

    With a depth measurement (``measured``): the top at its measured height and near edge, the
    object a cylinder at its measured centre, half-width and height, and so every other object seen on the top
    (``TableTop.others``: ``obj1``, ``obj2``, ...). From the planner's approach
    point alone: the top ``TABLE_TOP_BELOW_POINT_M`` under it, its front edge
    ``TABLE_EDGE_BEHIND_POINT_M`` nearer (the labels' bounds: the highest top, the nearest edge), and a
    cylinder of radius ``OBJECT_RADIUS_M`` just beyond the point along the palm's approach (the
    hand on the object's side, seen from ``viewer_xy``, reaches it from outside: the object lies
    toward the robot's mid-line)."""
    fwd, left = rot(heading_yaw).T
    p = np.asarray(p_surface, float)
    depth, width = 0.6, 1.4
    if measured is not None:
        top = measured.top_z_m
        centre = (measured.edge_fwd_m + depth / 2) * fwd + float(p[:2] @ left) * left
        c, radius = measured.object_center[:2], max(measured.object_half_width_m, 0.01)
        hh = max(measured.object_center[2] - top, 0.01)
    else:
        top = float(p[2] - TABLE_TOP_BELOW_POINT_M)
        centre = p[:2] + (depth / 2 - TABLE_EDGE_BEHIND_POINT_M) * fwd
        c = p[:2] - OBJECT_RADIUS_M * side_of(p, viewer_xy, heading_yaw) * left
        radius, hh = OBJECT_RADIUS_M, 0.05
    sc = Scene("perceived", 0)
    sc.items.append(make_table("table0", centre, float(heading_yaw), depth, width, top, (0.5, 0.5, 0.5, 1.0)))
    sc.items.append(SceneItem("obj0", "object", (float(c[0]), float(c[1]), top + hh), 0.0,
                              [SceneGeom("cylinder", (radius, hh))]))
    for k, (oc, oh) in enumerate(measured.others if measured is not None else [], start=1):
        ohh = max(float(oc[2]) - top, 0.01)  # the other objects seen on the top, as cylinders the same way
        sc.items.append(SceneItem(f"obj{k}", "object", (float(oc[0]), float(oc[1]), top + ohh), 0.0,
                                  [SceneGeom("cylinder", (max(float(oh), 0.01), ohh))]))
    return sc
