"""MuJoCo and Pinocchio agree on the G1: frame poses, Jacobians, CoM and gravity torques."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from control.kinematics import PALM_FRAMES, base_velocity_world, mj_to_pin
from models.g1 import constants as C

from .conftest import random_qpos

SITES = [(C.PALM_SITES["left"], PALM_FRAMES["left"]), (C.PALM_SITES["right"], PALM_FRAMES["right"]),
         (C.FOOT_SITES["left"], C.FOOT_SITES["left"]), (C.IMU_SITE, C.IMU_SITE)]


@pytest.mark.parametrize("seed", range(5))
def test_frame_poses_agree(flat_world, pin_model, seed):
    m = flat_world.model
    d = mujoco.MjData(m)
    d.qpos[:] = random_qpos(m, np.random.default_rng(seed))
    mujoco.mj_kinematics(m, d)
    pd = pin_model.createData()
    pin.framesForwardKinematics(pin_model, pd, mj_to_pin(flat_world.joints, d.qpos))
    for site, frame in SITES:
        sid = m.site(site).id
        T = pd.oMf[pin_model.getFrameId(frame)]
        np.testing.assert_allclose(T.translation, d.site_xpos[sid], atol=1e-9, err_msg=site)
        np.testing.assert_allclose(T.rotation, d.site_xmat[sid].reshape(3, 3), atol=1e-9, err_msg=site)


@pytest.mark.parametrize("seed", range(3))
def test_palm_jacobians_agree(flat_world, pin_model, seed):
    """Same site velocity for the same motion; MuJoCo's base linear velocity is in the world
    frame, Pinocchio's in the base frame."""
    m = flat_world.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(100 + seed)
    d.qpos[:] = random_qpos(m, rng)
    d.qvel[:] = rng.normal(size=m.nv)
    mujoco.mj_forward(m, d)
    q, v = mj_to_pin(flat_world.joints, d.qpos, d.qvel)
    pd = pin_model.createData()
    pin.computeJointJacobians(pin_model, pd, q)
    pin.framesForwardKinematics(pin_model, pd, q)
    for site, frame in SITES[:2]:
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, m.site(site).id)
        J = pin.getFrameJacobian(pin_model, pd, pin_model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[:3] @ v, jp @ d.qvel[:m.nv], atol=1e-9)
        np.testing.assert_allclose(J[3:] @ v, jr @ d.qvel[:m.nv], atol=1e-9)


def test_palm_jacobian_matches_finite_differences(flat_world, pin_model):
    m = flat_world.model
    q = mj_to_pin(flat_world.joints, random_qpos(m, np.random.default_rng(7)))
    pd = pin_model.createData()
    f = pin_model.getFrameId(PALM_FRAMES["right"])
    pin.computeJointJacobians(pin_model, pd, q)
    pin.framesForwardKinematics(pin_model, pd, q)
    J = pin.getFrameJacobian(pin_model, pd, f, pin.LOCAL_WORLD_ALIGNED)[:3]
    p0 = pd.oMf[f].translation.copy()
    eps = 1e-6
    J_fd = np.zeros_like(J)
    for i in range(pin_model.nv):
        dv = np.zeros(pin_model.nv)
        dv[i] = eps
        pin.framesForwardKinematics(pin_model, pd, pin.integrate(pin_model, q, dv))
        J_fd[:, i] = (pd.oMf[f].translation - p0) / eps
    np.testing.assert_allclose(J, J_fd, atol=1e-5)


def test_com_mass_and_gravity_agree(flat_world, pin_model):
    m = flat_world.model
    d = mujoco.MjData(m)
    d.qpos[:] = random_qpos(m, np.random.default_rng(3))
    mujoco.mj_forward(m, d)
    q = mj_to_pin(flat_world.joints, d.qpos)
    pd = pin_model.createData()
    assert pin.computeTotalMass(pin_model) == pytest.approx(m.body_subtreemass[1], abs=1e-9)
    np.testing.assert_allclose(pin.centerOfMass(pin_model, pd, q), d.subtree_com[1], atol=1e-9)
    g = pin.computeGeneralizedGravity(pin_model, pd, q)
    t = flat_world.joints
    np.testing.assert_allclose(g[t.pin_v], d.qfrc_bias[t.mj_qvel], atol=1e-8)  # qvel = 0: bias is gravity


@pytest.mark.parametrize("seed", range(3))
def test_base_velocity_world_is_mujocos_free_joint_velocity(flat_world, seed):
    """MuJoCo's free joint keeps the linear velocity in world axes, Pinocchio's free flyer in the base frame."""
    m = flat_world.model
    rng = np.random.default_rng(200 + seed)
    qpos, qvel = random_qpos(m, rng), rng.normal(size=m.nv)
    q, v = mj_to_pin(flat_world.joints, qpos, qvel)
    assert np.linalg.norm(v[0:3] - qvel[0:3]) > 1e-3  # a tilted, turned base: the frames differ
    np.testing.assert_allclose(base_velocity_world(q, v), qvel[0:3], atol=1e-12)
