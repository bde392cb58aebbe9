"""Head camera: shapes, and depth that matches the closed-form ray/floor intersection."""

import mujoco
import numpy as np

from g1_stack.sim.camera import HeadCamera
from g1_stack.sim.world import place_robot
from models.g1 import constants as C


def test_head_camera_depth_matches_floor_plane(flat_world):
    m = flat_world.model
    d = mujoco.MjData(m)
    place_robot(flat_world, d)
    cam = HeadCamera(m)
    rgb, depth, seg = cam.rgb(d), cam.depth(d), cam.segmentation(d)
    assert rgb.shape == (64, 64, 3) and rgb.dtype == np.uint8
    assert depth.shape == (64, 64) and seg.shape == (64, 64)
    K = cam.intrinsics
    cid = m.camera(C.HEAD_CAMERA).id
    p_cam, R_cam = d.cam_xpos[cid], d.cam_xmat[cid].reshape(3, 3)  # MuJoCo camera: looks along -z, y up
    checked = 0
    for v in range(40, 64, 6):
        for u in range(4, 64, 12):
            if seg[v, u] != flat_world.floor_geom:
                continue
            ray_cam = np.array([(u - K.cx) / K.fx, -(v - K.cy) / K.fy, -1.0])  # depth = 1 along the axis
            ray_world = R_cam @ ray_cam
            t = -p_cam[2] / ray_world[2]  # floor z = 0
            assert abs(depth[v, u] - t) < 0.02 * t, (u, v, depth[v, u], t)
            checked += 1
    assert checked >= 5
    cam.close()
