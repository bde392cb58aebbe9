"""Derived PD gains give the second-order response they promise (closed form), and the step
tool's metrics read a simulated step correctly."""

import mujoco
import numpy as np
import pytest

from control.gains import analyse_step, derive_gains, pd_from_inertia
from g1_stack.robot.mujoco_backend import motor_law

HINGE = """<mujoco><option timestep="0.0005" gravity="0 0 0" integrator="RK4"/><worldbody><body>
<joint name="j" type="hinge" axis="0 0 1" armature="0.01"/>
<geom type="box" size="0.2 0.05 0.05" mass="2" pos="0.2 0 0"/></body></worldbody>
<actuator><motor joint="j"/></actuator></mujoco>"""


@pytest.mark.parametrize("zeta", [0.3, 0.7])
def test_pd_from_inertia_matches_second_order_closed_form(zeta):
    m = mujoco.MjModel.from_xml_string(HINGE)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((1, 1))
    mujoco.mj_fullM(m, d, M)
    f_hz = 3.0
    kp, kd = pd_from_inertia(M[0, 0], 2 * np.pi * f_hz, zeta)
    ts, qs = [], []
    for _ in range(int(2.0 / m.opt.timestep)):
        tau, _ = motor_law(np.zeros(1), np.array([kp]), np.array([kd]), np.array([0.1]), np.zeros(1),
                           d.qpos[:1], d.qvel[:1], np.array([1e6]))
        d.ctrl[0] = tau[0]
        mujoco.mj_step(m, d)
        ts.append(d.time)
        qs.append(d.qpos[0])
    r = analyse_step(np.array(ts), np.array(qs), np.zeros(len(ts)), 0.0, 0.1, 0.0, "j")
    expected = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    assert r.overshoot_pct == pytest.approx(expected, rel=0.03)
    wd = 2 * np.pi * f_hz * np.sqrt(1 - zeta**2)
    assert r.rise_time_s < np.pi / wd  # reaches 90 % before the first peak
    assert r.steady_state_error_rad < 1e-4


def test_derived_gains_for_the_g1_use_joint_inertia(flat_world):
    m = flat_world.model
    rows = derive_gains(m, m.key_qpos[m.key("stand").id], omega_hz=4.0, zeta=0.7)
    assert len(rows) == 29
    w = 2 * np.pi * 4.0
    for r in rows:
        assert r.inertia >= r.armature > 0
        assert r.kp == pytest.approx(r.inertia * w**2)
        assert r.kd == pytest.approx(2 * 0.7 * r.inertia * w)
    arm_only = derive_gains(m, m.key_qpos[m.key("stand").id], 4.0, 0.7, reflected_only=True)
    assert all(a.kp == pytest.approx(a.armature * w**2) for a in arm_only)


def test_step_tool_runs_on_the_standing_robot(tmp_path):
    from g1_stack.tune import step_response

    s = step_response("left_elbow_joint", 0.2, tmp_path, duration_s=1.0)
    assert not s["fell"]
    assert s["rise_time_s"] is not None and s["rise_time_s"] < 0.3
    assert s["steady_state_error_rad"] < 0.02
    assert (tmp_path / "step_left_elbow_joint.png").is_file()
    with pytest.raises(ValueError, match="not a G1 joint"):
        step_response("left_elbo_joint", 0.2, tmp_path)
