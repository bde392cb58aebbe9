"""Leg odometry against simulator ground truth, and its contact schedule."""

import numpy as np
import pytest
import pinocchio as pin

from control.estimation import LegOdometry
from control.reach import ReachController
from g1_stack.robot.mujoco_backend import MujocoRobot
from g1_stack.sim.truth import SimTruth


def test_odometry_tracks_truth_through_a_reach_and_contact_changes(flat_world, pin_model):
    robot = MujocoRobot(flat_world)
    ctrl = ReachController(pin_model, flat_world.joints, flat_world.model, [], 0.002)
    ctrl.reset(robot.read(), (0.0, 0.0, 0.0))
    # a whole-body motion: reach the right palm forward and up; the base moves with the legs
    ctrl.plan_reach(np.array([0.3, -0.25, 0.95]), np.eye(3), "right", 0.0)
    odo = LegOdometry(pin_model, flat_world.joints)
    odo.reset(robot.read(), (0.0, 0.0, 0.0))
    worst = worst_v = 0.0
    sq = []
    for k in range(1000):
        robot.write(ctrl.step(robot.read(), robot.time_s))
        robot.advance(0.002)
        if k == 300:
            odo.update(robot.read())
            odo.set_contacts(True, False)  # the schedule says: only the left sole carries
        if k == 600:
            odo.update(robot.read())
            odo.set_contacts(True, True)  # the right sole is anchored again where it is
        est = odo.update(robot.read())
        worst = max(worst, float(np.linalg.norm(est.q[:3] - robot.data.qpos[:3])))
        v_true = robot.data.qvel[:3]
        R = robot.data.xmat[1].reshape(3, 3)
        if k >= 50:  # after the soles' contacts have formed (the robot starts touching at zero depth)
            err_v = float(np.abs(R @ est.v[:3] - v_true).max())
            worst_v = max(worst_v, err_v)
            sq.append(err_v**2)
    assert worst < 0.005, worst  # base position [m]
    # base velocity [m/s]: peaks come from the soles rocking on their contact points
    assert worst_v < 0.1, worst_v
    assert np.sqrt(np.mean(sq)) < 0.02


def _reach_velocity_errors(world, pin_model, crossover_hz):
    """Per tick of a whole-body reach (after 0.1 s): the worst axis error of the base velocity against the truth."""
    robot = MujocoRobot(world)
    ctrl = ReachController(pin_model, world.joints, world.model, [], 0.002)
    ctrl.reset(robot.read(), (0.0, 0.0, 0.0))
    ctrl.plan_reach(np.array([0.3, -0.25, 0.95]), np.eye(3), "right", 0.0)
    odo = LegOdometry(pin_model, world.joints, velocity_crossover_hz=crossover_hz)
    odo.reset(robot.read(), (0.0, 0.0, 0.0))
    errs = []
    for k in range(1000):
        robot.write(ctrl.step(robot.read(), robot.time_s))
        robot.advance(0.002)
        est = odo.update(robot.read())
        if k >= 50:
            R = robot.data.xmat[1].reshape(3, 3)
            errs.append(float(np.abs(R @ est.v[:3] - robot.data.qvel[:3]).max()))
    return np.array(errs)


def test_complementary_velocity_is_closer_to_truth_than_the_kinematics(flat_world, pin_model):
    """The soles rocking on their contact points read in the kinematics as base velocity (peaks ~0.06 m/s) that the
    accelerometer does not feel: with the accelerometer above 5 Hz the worst and the RMS error against the simulator's
    truth are at least 1.5 times smaller (measured: 0.061 -> 0.029 and 0.016 -> 0.0075 m/s)."""
    kin = _reach_velocity_errors(flat_world, pin_model, 0.0)
    comp = _reach_velocity_errors(flat_world, pin_model, 5.0)
    assert comp.max() * 1.5 < kin.max(), (comp.max(), kin.max())
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    assert rms(comp) * 1.5 < rms(kin), (rms(comp), rms(kin))


def test_velocity_options_are_checked(flat_world, pin_model):
    for kw in ("velocity_crossover_hz", "velocity_slew_m_s2"):
        with pytest.raises(ValueError, match=kw):
            LegOdometry(pin_model, flat_world.joints, **{kw: -1.0})


def test_no_sole_in_contact_is_an_error(flat_world, pin_model):
    robot = MujocoRobot(flat_world)
    odo = LegOdometry(pin_model, flat_world.joints)
    odo.reset(robot.read(), (0.0, 0.0, 0.0))
    odo.update(robot.read())
    with pytest.raises(ValueError, match="at least one sole"):
        odo.set_contacts(False, False)


def test_imu_site_offset_matches_the_mujoco_model(flat_world):
    """``C.IMU_POS_IN_PELVIS_M`` (the accelerometer's place, used by the fused odometry) against the model."""
    from models.g1 import constants as C

    m = flat_world.model
    site = m.site(C.IMU_SITE)
    assert m.site_bodyid[site.id] == m.body(C.BASE_BODY).id
    np.testing.assert_allclose(m.site_pos[site.id], C.IMU_POS_IN_PELVIS_M, atol=1e-9)


def _filter(**kw):
    from control.estimation import ImuFusionConfig, ImuLegFilter

    f = ImuLegFilter(ImuFusionConfig(enabled=True, **kw))
    f.reset(np.array([0.0, 0.0, 0.7]), {"left": np.array([0.0, 0.1, 0.0])})
    return f


def test_imu_filter_gives_a_sliding_contact_its_slide():
    """A still body (the accelerometer reads gravity only) whose one anchored contact slides 10 mm in 20 ms: leg
    odometry alone would move the body back by the whole 10 mm; the filter moves the contact instead (the body
    within 2 mm of where it was), and flags the slip."""
    f = _filter(acc_noise=0.02, slip_gate=4.0)
    R, acc, r = np.eye(3), np.array([0.0, 0.0, 9.81]), np.array([0.0, 0.1, -0.7])
    for _ in range(1500):  # 3 s standing: the bias converges
        f.predict(0.002, R, acc)
        f.correct({"left": r}, 0.0)
    assert not f.slipping["left"]
    p0, c0 = f.position.copy(), f.x[6:9].copy()
    flagged = False
    for _ in range(10):
        r = r + np.array([0.001, 0.0, 0.0])
        f.predict(0.002, R, acc)
        f.correct({"left": r}, 0.0)
        flagged |= f.slipping["left"]
    assert flagged
    assert np.linalg.norm(f.position - p0) < 0.002, f.position - p0
    assert np.linalg.norm(f.x[6:9] - c0 - [0.01, 0, 0]) < 0.002


def test_compiled_filter_steps_match_the_textbook_kalman_filter():
    """``ImuLegFilter``'s compiled predict/correct against the textbook equations written out here (x+ = F x + B u,
    P+ = F P F^T + Q; K = P H^T S^-1, x += K y, P = (I - K H) P), over 200 random steps with one and two contacts,
    a tilted orientation and a slip now and then (whose prior widening is applied to the reference by hand), each step
    from the filter's own state."""
    f = _filter(slip_gate=4.0)
    f.land("right", np.array([0.0, -0.1, -0.7]))
    rng = np.random.default_rng(5)
    x, P = f.x.copy(), f.P.copy()
    c, dt = f.cfg, 0.002
    slips = 0
    for k in range(200):
        R = pin.exp3(rng.normal(0, 0.1, 3))
        acc = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.5, 3)
        sides = ("left",) if k % 3 == 0 else ("left", "right")
        if k % 3 == 0:
            f.lift("right")
        elif not f.on["right"]:
            f.land("right", np.array([0.0, -0.1, -0.7]))
            x, P = f.x.copy(), f.P.copy()
        # prediction
        F = np.eye(15)
        F[0:3, 3:6] = np.eye(3) * dt
        F[0:3, 12:15] = -0.5 * R * dt**2
        F[3:6, 12:15] = -R * dt
        u = R @ acc + f.G  # the input; the bias's part is in F
        x = F @ x + np.concatenate([0.5 * u * dt**2, u * dt, np.zeros(9)])
        q = np.zeros(15)
        q[3:6], q[12:15] = c.acc_noise**2 * dt, c.acc_bias_walk**2 * dt
        q[6:9] = c.contact_walk**2 * dt  # left: always anchored
        q[9:12] = (c.contact_walk**2 if len(sides) == 2 else 1.0) * dt
        P = F @ P @ F.T + np.diag(q)
        f.predict(dt, R, acc)
        np.testing.assert_allclose(f.x, x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(f.P, P, rtol=1e-9, atol=1e-15)
        # correction: each contact point from the IMU, and its height on the floor
        r = {s: x[6:9] - x[0:3] + rng.normal(0, 0.002 if k % 17 else 0.05, 3) if s == "left"
             else x[9:12] - x[0:3] + rng.normal(0, 0.002, 3) for s in sides}
        rows, z, noise = [], [], []
        for s in sides:
            i = 6 if s == "left" else 9
            Hs = np.zeros((4, 15))
            Hs[0:3, 0:3], Hs[0:3, i:i + 3], Hs[3, i + 2] = -np.eye(3), np.eye(3), 1.0
            rows.append(Hs)
            z += list(r[s]) + [0.0]
            noise += [c.kinematics_noise**2] * 3 + [c.floor_noise**2]
        H, z, Rn = np.vstack(rows), np.array(z), np.diag(noise)
        y = z - H @ x
        S = H @ P @ H.T + Rn
        for j, s in enumerate(sides):
            g = slice(4 * j, 4 * j + 3)
            if y[g] @ np.linalg.solve(S[g, g], y[g]) > c.slip_gate:
                i = 6 if s == "left" else 9
                P[i:i + 3, i:i + 3] += np.eye(3) * (y[g] @ y[g])
                slips += 1
        S = H @ P @ H.T + Rn
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ y
        P = (np.eye(15) - K @ H) @ P
        f.correct(r, 0.0)
        np.testing.assert_allclose(f.x, x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(f.P, P, rtol=1e-6, atol=1e-13)
        x, P = f.x.copy(), f.P.copy()  # each step checked on its own: the two forms' rounding differs
    assert slips >= 5, slips  # the slip branch was exercised


def test_imu_filter_estimates_the_accelerometer_bias_while_standing(flat_world, pin_model):
    """The simulator's accelerometer given a bias (IMU frame): the fused odometry of a standing robot estimates it
    within 0.01 m/s^2 in 3 s and holds the base within 3 mm of the truth, where integrating the biased
    accelerometer alone would be 0.5 * 0.05 * 3^2 = 0.22 m off."""
    from control.estimation import ImuFusionConfig
    from control.reach import ReachController

    bias = np.array([0.05, -0.04, 0.03])
    robot = MujocoRobot(flat_world, acc_bias_mps2=bias, acc_noise_mps2=0.01, noise_seed=3)
    ctrl = ReachController(pin_model, flat_world.joints, flat_world.model, [], 0.002)
    ctrl.reset(robot.read(), (0.0, 0.0, 0.0))
    odo = LegOdometry(pin_model, flat_world.joints, imu=ImuFusionConfig(enabled=True))
    odo.reset(robot.read(), (0.0, 0.0, 0.0))
    worst = 0.0
    for k in range(1500):
        robot.write(ctrl.step(robot.read(), robot.time_s))
        robot.advance(0.002)
        est = odo.update(robot.read())
        if k >= 50:
            worst = max(worst, float(np.linalg.norm(est.q[:3] - robot.data.qpos[:3])))
    assert np.abs(odo.imu.bias - bias).max() < 0.01, odo.imu.bias
    assert worst < 0.003, worst



def _reach_palm_track(world, pin_model, skip_rng=None, t_end_s=2.5):
    """Palm (truth) every 20 ms of a reach. With ``skip_rng`` the control loop sees the state
    only every 2 or 3 physics steps, as a busy computer on a real-time robot does."""

    robot = MujocoRobot(world)
    ctrl = ReachController(pin_model, world.joints, world.model, [], 0.002)
    ctrl.reset(robot.read(), (0.0, 0.0, 0.0))
    ctrl.plan_reach(np.array([0.3, -0.25, 0.95]), np.eye(3), "right", 0.0)
    track = {}
    while robot.time_s < t_end_s:
        robot.write(ctrl.step(robot.read(), robot.time_s))
        n = 1 if skip_rng is None else int(skip_rng.integers(2, 4))
        for _ in range(n):
            robot.advance(0.002)
            k = int(round(robot.time_s / 0.002))
            if k % 10 == 0:
                track[k] = SimTruth(world, robot).palm("right")[0]
    return track


def test_reach_keeps_its_timing_when_the_loop_misses_ticks(flat_world, pin_model):
    """A loop at 200 Hz on average (every 2-3 physics steps) moves the palm along the same
    trajectory in time as the 500 Hz loop: the reference advances by the time that passed.
    (Advancing it one period per call ran the reach at half speed and then caught up.)"""
    every = _reach_palm_track(flat_world, pin_model)
    busy = _reach_palm_track(flat_world, pin_model, np.random.default_rng(0))
    worst = max(float(np.linalg.norm(busy[k] - every[k])) for k in busy if k in every)
    final = float(np.linalg.norm(busy[max(busy)] - every[max(busy)]))
    assert worst < 0.015 and final < 0.003, (worst, final)  # 8.2 mm and 0.8 mm here; one period per call: 152 mm, 9 mm


def test_the_palm_speed_of_a_reach_follows_the_truth_and_ignores_a_gyro_bias(flat_world, pin_model):
    """The reach's palm speed (its settle test) against the simulator's palm speed through a whole-body reach, on a
    robot whose gyro reads 0.005 rad/s off on every axis: within 3 mm/s and 5 % while the palm moves and after, where
    through the base's estimated velocity the bias alone reads as 5-9 mm/s of a still palm."""
    from g1_stack.sim.perturb import PerturbConfig

    robot = MujocoRobot(flat_world, perturb=PerturbConfig(imu_gyro_bias_rad_s=(0.005, 0.005, 0.005)))
    truth = SimTruth(flat_world, robot)
    ctrl = ReachController(pin_model, flat_world.joints, flat_world.model, [], 0.002)
    ctrl.reset(robot.read(), (0.0, 0.0, 0.0))
    ctrl.plan_reach(np.array([0.3, -0.25, 0.95]), np.eye(3), "right", 0.0)
    prev, errs, speeds = None, [], []
    for k in range(2000):
        robot.write(ctrl.step(robot.read(), robot.time_s))
        robot.advance(0.002)
        p = truth.palm("right")[0]
        if prev is not None and k >= 50 and k % 10 == 0:
            speed = float(np.linalg.norm(p - prev)) / 0.002  # the truth, over the last step
            errs.append(abs(ctrl.palm_estimate("right")[2] - speed) / (0.003 + 0.05 * speed))
            speeds.append(speed)
        prev = p.copy()
    assert max(speeds) > 0.05  # the palm moved
    assert np.percentile(errs, 90) < 1.0, np.percentile(errs, 90)  # within 3 mm/s + 5 % of the speed
    assert ctrl.palm_estimate("right")[2] < 0.003  # still at the end
