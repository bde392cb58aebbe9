"""Standing balance: the torque-motor G1 stands at robot-like gains with the balance
controller and falls with joint PD alone (as measured in shared/FACTS.md); the feed-forward
is a static equilibrium when the CoP sits under the CoM."""

import numpy as np
import pinocchio as pin
import pytest

from control.balance import BalanceConfig, StandingBalance
from control.estimation import LegOdometry
from models.g1.messages import LowCmd
from g1_stack.robot.mujoco_backend import MujocoRobot


def _stand_for(world, pin_model, seconds, cfg):
    robot = MujocoRobot(world)
    odo = LegOdometry(pin_model, world.joints)
    bal = StandingBalance(pin_model, world.joints, cfg)
    st = robot.read()
    odo.reset(st, (0.0, 0.0, 0.0))
    est = odo.update(st)
    q_ref = est.q_motor.copy()
    com_ref = pin.centerOfMass(pin_model, pin_model.createData(), est.q).copy()
    cmd = LowCmd()
    cmd.motor_cmd.mode[:29] = 1
    sl = world.joints.motor
    for _ in range(int(seconds / 0.002)):
        est = odo.update(robot.read())
        out = bal.compute(est, q_ref, np.zeros(29), com_ref)
        out.fill(cmd, sl)
        robot.write(cmd)
        robot.step()
    return robot, odo


@pytest.mark.slow
def test_stands_with_balance_and_falls_with_pd_only(flat_world, pin_model):
    robot, odo = _stand_for(flat_world, pin_model, 4.0, BalanceConfig())
    assert robot.data.qpos[2] > 0.75
    est = odo.update(robot.read())
    np.testing.assert_allclose(est.q[:3], robot.data.qpos[:3], atol=0.01)  # leg odometry vs truth
    fallen, _ = _stand_for(flat_world, pin_model, 4.0, BalanceConfig(feedforward=False))
    assert fallen.data.qpos[2] < 0.5


def _max_joint_speed(world, pin_model, use_ff: bool, seconds: float = 0.3) -> float:
    robot = MujocoRobot(world)
    odo = LegOdometry(pin_model, world.joints)
    bal = StandingBalance(pin_model, world.joints, BalanceConfig(k_dcm=0.0))
    st = robot.read()
    odo.reset(st, (0.0, 0.0, 0.0))
    est = odo.update(st)
    com = pin.centerOfMass(pin_model, pin_model.createData(), est.q).copy()
    cmd = LowCmd()
    cmd.motor_cmd.mode[:29] = 1  # kp = kd = 0: torque only
    fastest = 0.0
    for k in range(int(seconds / 0.002)):
        est = odo.update(robot.read())
        out = bal.compute(est, est.q_motor, np.zeros(29), com)
        cmd.motor_cmd.tau[world.joints.motor] = out.tau if use_ff else 0.0
        robot.write(cmd)
        robot.step()
        if k >= 50:  # after the soles' contacts have formed (the robot starts touching at zero depth)
            fastest = max(fastest, float(np.abs(robot.data.qvel[world.joints.mj_qvel]).max()))
    return fastest


def test_feedforward_alone_holds_the_standing_robot_still(flat_world, pin_model):
    """With no PD at all, the contact-consistent gravity torques keep the robot in static
    equilibrium (MuJoCo's contact dynamics are the independent judge); zero torque collapses it."""
    assert _max_joint_speed(flat_world, pin_model, use_ff=True) < 0.05
    assert _max_joint_speed(flat_world, pin_model, use_ff=False) > 0.5
