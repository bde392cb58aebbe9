"""Leg odometry against simulator ground truth, and its contact schedule."""

import numpy as np
import pytest

from control.estimation import LegOdometry
from control.reach import ReachController
from g1_stack.robot.mujoco_backend import MujocoRobot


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


def test_no_sole_in_contact_is_an_error(flat_world, pin_model):
    robot = MujocoRobot(flat_world)
    odo = LegOdometry(pin_model, flat_world.joints)
    odo.reset(robot.read(), (0.0, 0.0, 0.0))
    odo.update(robot.read())
    with pytest.raises(ValueError, match="at least one sole"):
        odo.set_contacts(False, False)
