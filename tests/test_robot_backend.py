"""The in-process robot: the motor-driver law, clamping, and bad commands rejected."""

import numpy as np

from models.g1.messages import LowCmd
from g1_stack.robot.mujoco_backend import MujocoRobot, motor_law
from models.g1 import constants as C


def test_motor_law_closed_form_and_clamp():
    tau, clamped = motor_law(np.array([1.0, 0.0]), np.array([10.0, 100.0]), np.array([1.0, 2.0]),
                             np.array([0.1, 1.0]), np.array([0.0, 0.0]), np.array([0.0, 0.0]),
                             np.array([0.5, 0.0]), np.array([50.0, 50.0]))
    np.testing.assert_allclose(tau, [1.0 + 10 * 0.1 - 0.5, 50.0])  # second: 100 N m clamped to 50
    assert list(clamped) == [False, True]


def _cmd(robot, q_des, kp, kd=0.0, tau=0.0):
    cmd = LowCmd()
    mc = cmd.motor_cmd
    mc.mode[:29] = 1
    mc.q[:29], mc.kp[:29], mc.kd[:29], mc.tau[:29] = q_des, kp, kd, tau
    return cmd


def test_applied_torque_is_clamped_to_joint_limit(flat_world):
    robot = MujocoRobot(flat_world)
    st = robot.read()
    q = st.motor_state.q[:29].astype(float)
    robot.write(_cmd(robot, q + 2.0, kp=500.0))  # 1000 N m asked of every joint
    robot.step()
    tau_max = np.array([j.tau_max_nm for j in C.JOINTS])
    applied = robot.data.actuator_force[flat_world.joints.mj_ctrl]
    np.testing.assert_allclose(applied, tau_max, rtol=1e-9)
    assert robot.clamp_steps == 1
    np.testing.assert_allclose(robot.read().motor_state.tau_est[:29], tau_max, rtol=1e-6)


def test_nan_and_negative_gain_commands_are_rejected_and_previous_held(flat_world):
    robot = MujocoRobot(flat_world)
    q = robot.read().motor_state.q[:29].astype(float)
    good = _cmd(robot, q, kp=100.0, kd=2.0)
    robot.write(good)
    bad = _cmd(robot, q, kp=100.0)
    bad.motor_cmd.q[3] = np.nan
    robot.write(bad)
    neg = _cmd(robot, q, kp=-5.0)
    robot.write(neg)
    assert robot.rejected_cmds == 2
    assert "non-finite q" in robot.reject_reasons[0]
    np.testing.assert_allclose(robot._kp, 100.0)  # the good command is still in force
    robot.advance(0.02)
    assert np.all(np.isfinite(robot.data.qpos))


def test_disabled_motors_apply_no_torque(flat_world):
    robot = MujocoRobot(flat_world)
    cmd = _cmd(robot, 1.0, kp=100.0)
    cmd.motor_cmd.mode[:29] = 0
    robot.write(cmd)
    robot.step()
    assert np.all(robot.data.actuator_force == 0.0)


def test_lowstate_carries_joint_state_in_motor_order(flat_world):
    robot = MujocoRobot(flat_world)
    robot.advance(0.01)
    st = robot.read()
    t = flat_world.joints
    np.testing.assert_allclose(st.motor_state.q[t.motor], robot.data.qpos[t.mj_qpos], atol=1e-6)
    w = robot.data.xquat[flat_world.model.body("pelvis").id]
    np.testing.assert_allclose(np.abs(st.imu_state.quaternion @ w), 1.0, atol=1e-6)
    assert st.tick == 10  # ms
