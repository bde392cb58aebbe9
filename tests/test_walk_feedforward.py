"""Walking, the feed-forward and reference-IK stages: the commanded CoP kept off the soles' corners, the vertical
momentum task against MuJoCo's angular momentum and its counter-swing, the upper body's inverse dynamics."""

import mujoco
import numpy as np
import pytest

from control.locomotion import gait as G
from control.locomotion.feedforward import ContactFeedForward, CopConfig, FeedForwardConfig
from models.config import ConfigError, from_dict
from models.g1 import constants as C


class _Sole:
    """An estimator stand-in: every sole at (center, yaw)."""

    def __init__(self, center, yaw):
        self.pose = (center, yaw)

    def sole_pose(self, side):
        return self.pose


def _cop_clip(cut: float, center, yaw):
    return ContactFeedForward(CopConfig(corner_cut=cut), FeedForwardConfig(), G.GaitParams(), _Sole(center, yaw),
                              None, 0.002)


def test_the_commanded_cop_is_kept_off_the_soles_corners():
    """corner_cut: the CoP clipped to the sole's support patch less its corners, |u| + |v| <= 2 - cut in the
    patch's half sizes (u, v), checked in the (yawed) sole's frame against the nearest point of that octagon found by
    brute force over a grid (in u, v); a CoP inside it is kept, cut 0 is the plain rectangle, and the cut fades out
    linearly over the gait's fast-walking speeds."""
    center, yaw = np.array([0.4, -0.2]), 0.6
    still = np.zeros(3)
    R = G.rot(yaw)
    rng = np.random.default_rng(3)
    g = np.linspace(-1.0, 1.0, 801)
    U, V = np.meshgrid(g, g)
    for cut in (0.5, 0.8):
        ff = _cop_clip(cut, center, yaw)
        half = ff.cop_cfg.half_m
        inside = np.abs(U) + np.abs(V) <= 2.0 - cut
        grid = np.stack([U[inside], V[inside]], axis=1)
        for _ in range(20):  # in the patch, past the cut
            uv = rng.uniform(1.0 - cut / 2.0, 1.0, 2) * rng.choice([-1.0, 1.0], 2)
            got = R.T @ (ff.clip_to_sole(center + R @ (uv * half), "left", still) - center) / half
            best = grid[np.argmin(np.sum((grid - uv) ** 2, axis=1))]
            assert np.abs(got).sum() == pytest.approx(2.0 - cut)
            assert got == pytest.approx(best, abs=4e-3), (uv, got, best)
        far = ff.clip_to_sole(center + R @ np.array([1.0, -1.0]), "left", still)  # far past a corner
        assert R.T @ (far - center) == pytest.approx((1.0 - cut / 2.0) * half * np.array([1.0, -1.0]))
        p = center + R @ (np.array([0.9, 0.05]) * half)  # inside the octagon: kept
        assert ff.clip_to_sole(p, "left", still) == pytest.approx(p)
    # over the fast-walking speeds (0.5 -> 0.6 m/s forward) the cut fades out
    lo, hi = ff.gait.fast_speed_m_s
    for vx, k in ((0.5 * (lo + hi), 1.0 - cut / 4.0), (hi, 1.0), (0.8, 1.0)):
        fast = ff.clip_to_sole(center + R @ np.array([1.0, -1.0]), "left", np.array([vx, 0.0, 0.0]))
        assert R.T @ (fast - center) == pytest.approx(k * half * np.array([1.0, -1.0])), vx
    ff = _cop_clip(0.0, center, yaw)
    corner = ff.clip_to_sole(center + R @ np.array([1.0, 1.0]), "right", still)
    assert R.T @ (corner - center) == pytest.approx(ff.cop_cfg.half_m)
    with pytest.raises(ConfigError, match="corner_cut"):
        from_dict(CopConfig, {"corner_cut": 1.5}, "walking.cop")


def test_vertical_momentum_task_matches_mujoco_angular_momentum():
    """J v of the momentum task equals MuJoCo's own subtree angular momentum (mj_subtreeVel, another code path) for
    random joint rates with the base at rest, and is blind to the base turning the whole body."""
    import mink

    from control.ik.walking_ik import VerticalMomentumTask
    from control.locomotion.walking import build_ik_model

    m = build_ik_model()
    d = mujoco.MjData(m)
    d.qpos[:] = m.key("stand").qpos
    rng = np.random.default_rng(0)
    d.qpos[7:] += rng.uniform(-0.2, 0.2, m.nq - 7)
    conf = mink.Configuration(m, d.qpos.copy())
    task = VerticalMomentumTask(m, 1.0)
    J = task.compute_jacobian(conf)
    pel = m.body("pelvis").id
    for _ in range(3):
        d.qvel[:] = 0.0
        d.qvel[6:] = rng.normal(0.0, 1.0, m.nv - 6)
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        assert abs(float(J[0] @ d.qvel) - d.subtree_angmom[pel][2]) < 1e-9 * (1 + abs(d.subtree_angmom[pel][2]))
    v = np.zeros(m.nv)
    v[5] = 1.0  # the base yawing: the whole body turns, which the task leaves alone
    assert float(J[0] @ v) == 0.0
    with pytest.raises(ValueError, match="angmom_cost"):
        VerticalMomentumTask(m, -1.0)


def test_walking_ik_joint_limits_are_minks():
    """The walking IK's joint-limit inequalities (its matrix built once, the bounds per configuration) are exactly
    mink's ``ConfigurationLimit`` at random configurations, some beyond the limits."""
    import mink

    from control.ik.walking_ik import PreparedConfiguration, _PreparedConfigurationLimit
    from control.locomotion.walking import build_ik_model

    m = build_ik_model()
    ours, ref = _PreparedConfigurationLimit(m), mink.ConfigurationLimit(m)
    conf = PreparedConfiguration(m)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = m.key("stand").qpos.copy()
        q[7:] += rng.uniform(-1.5, 1.5, m.nq - 7)
        conf.update(q)
        a, b = ours.compute_qp_inequalities(conf, 0.01), ref.compute_qp_inequalities(conf, 0.01)
        np.testing.assert_array_equal(a.G, b.G)
        np.testing.assert_array_equal(a.h, b.h)


@pytest.mark.parametrize("arms_only", [False, True])
def test_momentum_task_swings_the_arms_against_the_swing_leg(arms_only):
    """The reference robot swinging a foot forward: with the task the arms and waist carry vertical angular momentum
    opposite to the legs', the joints' total (median over the swing) is at most half of what it is without (the
    stance sole then needs less friction torque; with ``angmom_arms_only`` only the arms and waist cancel, one tick
    late), and the swing sole still reaches its target."""
    from control.ik.walking_ik import WalkingIK, WalkingIkConfig
    from control.locomotion.walking import build_ik_model

    m = build_ik_model()
    q0 = m.key("stand").qpos.copy()
    legs = np.zeros(m.nv, bool)
    for name in C.LEG_JOINTS:
        legs[m.joint(name).dofadr[0]] = True
    upper = ~legs
    upper[:6] = False
    out = {}
    for cost in (0.0, 100.0):
        ik = WalkingIK(m, WalkingIkConfig(angmom_cost=cost, torso_yaw_cost=5.0, angmom_arms_only=arms_only,
                                          period_ticks=1))  # stepped every tick here
        ik.reset(q0)
        soles = {s: (ik.site_pos(s) + np.array(C.SOLE_CENTER_M), 0.0) for s in ("left", "right")}
        com0 = ik.com_position()
        p0 = soles["left"][0].copy()
        H = np.zeros((3, m.nv))
        l_legs, l_upper = [], []
        for k in range(150):  # 0.3 s: the left sole 0.15 m forward (min-jerk), CoM toward the right sole
            s = k / 149
            soles["left"] = (p0 + np.array([0.15 * (10 * s**3 - 15 * s**4 + 6 * s**5), 0.0, 0.04 * np.sin(np.pi * s)]), 0.0)
            a = min(1.0, 3 * s)
            com = com0 + np.array([0.0, soles["right"][0][1] - com0[1], 0.0]) * (a * a * (3 - 2 * a)) * 0.5
            ik.step(0.002, com, soles, 0.0)
            mujoco.mj_angmomMat(m, ik.conf.data, H, m.body("pelvis").id)
            l_legs.append(float(H[2, legs] @ ik.v[legs]))
            l_upper.append(float(H[2, upper] @ ik.v[upper]))
        l_legs, l_upper = np.array(l_legs), np.array(l_upper)
        foot_err = np.linalg.norm(ik.site_pos("left")[:2] + np.array(C.SOLE_CENTER_M[:2]) - (p0[:2] + [0.15, 0.0]))
        out[cost] = (float(np.median(np.abs(l_legs + l_upper))), float(np.median(l_legs * l_upper)), foot_err)
    assert out[100.0][0] < 0.5 * out[0.0][0], out
    assert out[100.0][1] < -0.01 and abs(out[0.0][1]) < 0.01, out  # the arms and waist turn against the legs (N^2 m^2 s^2)
    assert out[100.0][2] < 0.015 and out[0.0][2] < 0.015, out


def _arm_error_and_yaw_torque(world, upper_id: bool):
    """0.4 m/s forward, 2.5-4.5 s: the arms' RMS joint error against their reference, and the RMS rate of the
    robot's angular momentum about the vertical through its CoM (MuJoCo's subtree momentum, truth): the yaw torque
    the soles must carry."""
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingConfig, WalkingController
    from g1_stack.robot.mujoco_backend import MujocoRobot

    robot = MujocoRobot(world)
    ctrl = WalkingController(build_pin_model(), world.joints, 0.002,
                             WalkingConfig(feedforward=FeedForwardConfig(upper_id=upper_id)))
    ctrl.reset(robot.read(), world.scene.robot_start_xy_yaw)
    sl, pel = world.joints.motor, world.model.body(C.BASE_BODY).id
    arms = slice(C.NUM_MOTORS - len(C.ARM_JOINTS), C.NUM_MOTORS)
    err, L = [], []
    while robot.time_s < 4.5:
        t = robot.time_s
        ctrl.set_command(*((0.4, 0.0, 0.0) if t >= 1.0 else (0.0, 0.0, 0.0)))
        state = robot.read()
        cmd = ctrl.step(state, t)
        robot.write(cmd)
        robot.advance(0.002)
        if t > 2.5:
            err.append(cmd.motor_cmd.q[sl][arms] - state.motor_state.q[sl][arms])
            mujoco.mj_subtreeVel(world.model, robot.data)
            L.append(robot.data.subtree_angmom[pel][2])
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return rms(err), rms(np.diff(L) / 0.002)


def test_upper_body_inverse_dynamics_tracks_the_arm_swing_and_cuts_the_yaw_torque(flat_world):
    """The momentum task swings the arms against the swing leg; with their reference acceleration in the
    feed-forward (``feedforward.upper_id``) the arms track it closer than by the PD alone and the robot's vertical angular
    momentum changes less (measured: arm error 0.042 -> 0.015 rad, yaw torque 4.55 -> 4.17 N m RMS; with the IK every
    tick, ``ik.period_ticks`` 1: 0.040 -> 0.015 and 5.6 -> 4.4)."""
    err0, tz0 = _arm_error_and_yaw_torque(flat_world, False)
    err1, tz1 = _arm_error_and_yaw_torque(flat_world, True)
    assert err1 * 2.0 < err0, (err1, err0)
    assert tz1 < 0.95 * tz0, (tz1, tz0)
