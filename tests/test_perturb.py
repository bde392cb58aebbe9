"""``sim.perturb``: each perturbation changes what it says in the simulator, and only there: the controllers' own
models stay nominal and they see the perturbed robot only through LowState."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from control.kinematics import build_pin_model
from g1_stack.robot.mujoco_backend import MujocoRobot
from g1_stack.scenario import load_scenario
from g1_stack.sim.perturb import PerturbConfig, perturb_world
from g1_stack.sim.scene import FlatParams, generate_scene
from g1_stack.sim.world import build_world
from models.g1 import constants as C
from models.g1.messages import LowCmd


def _world():
    return build_world(generate_scene("flat", FlatParams(), 0))


def _robot_mass(model) -> float:
    return float(model.body_subtreemass[model.body(C.BASE_BODY).id])


def test_a_payload_adds_its_mass_and_link_scaling_stays_within_its_range():
    nominal = _world()
    m0 = _robot_mass(nominal.model)
    w = _world()
    perturb_world(w, PerturbConfig(torso_payload_kg=3.0), seed=0)
    assert _robot_mass(w.model) == pytest.approx(m0 + 3.0, abs=1e-9)
    w = _world()
    drawn = perturb_world(w, PerturbConfig(link_mass_pct=10.0), seed=4)
    scales = np.array(list(drawn["link_mass_scale"].values()))
    assert np.all((scales >= 0.9) & (scales <= 1.1)) and scales.std() > 0.01
    b = nominal.model.body("left_knee_link").id
    k = drawn["link_mass_scale"]["left_knee_link"]
    assert w.model.body_mass[b] == pytest.approx(k * nominal.model.body_mass[b])
    assert w.model.body_inertia[b] == pytest.approx(k * nominal.model.body_inertia[b])
    # the controllers' model is the nominal robot: Pinocchio's total mass is the unperturbed one
    pm = build_pin_model()
    assert pin.computeTotalMass(pm) == pytest.approx(m0, rel=1e-6)


def test_floor_tilt_tilts_the_floor_only_and_foot_friction_sets_the_feet_only():
    w = _world()
    g0 = w.model.opt.gravity.copy()
    perturb_world(w, PerturbConfig(floor_tilt_deg=(0.0, 3.0), foot_friction=0.5), seed=0)
    d = mujoco.MjData(w.model)
    mujoco.mj_kinematics(w.model, d)
    n = d.geom_xmat[w.floor_geom].reshape(3, 3)[:, 2]  # the floor's normal
    assert np.degrees(np.arctan2(abs(n[0]), n[2])) == pytest.approx(3.0, abs=1e-9) and n[1] == pytest.approx(0.0)
    assert np.all(w.model.opt.gravity == g0)
    assert np.all(w.model.geom_friction[w.foot_geoms, 0] == 0.5)
    others = np.setdiff1d(np.arange(w.model.ngeom), w.foot_geoms)
    assert not np.any(w.model.geom_friction[others, 0] == 0.5)


def test_driver_latency_delays_the_applied_torque_by_its_steps():
    w = _world()
    robot = MujocoRobot(w, perturb=PerturbConfig(motor_latency_steps=3))
    cmd = LowCmd()
    i = int(robot._motor[0])
    cmd.motor_cmd.mode[i] = 1
    cmd.motor_cmd.tau[i] = 5.0
    robot.write(cmd)
    applied = []
    for _ in range(5):
        robot.step()
        applied.append(float(robot._tau_applied[0]))
    assert applied == [0.0, 0.0, 0.0, 5.0, 5.0]
    prompt = MujocoRobot(_world())
    prompt.write(cmd)
    prompt.step()
    assert float(prompt._tau_applied[0]) == 5.0


def test_imu_bias_and_tilt_show_in_lowstate_and_encoder_noise_in_q():
    w = _world()
    bias, tilt = (0.01, -0.02, 0.005), (0.02, -0.01)
    robot = MujocoRobot(w, perturb=PerturbConfig(imu_gyro_bias_rad_s=bias, imu_tilt_bias_rad=tilt,
                                                 encoder_noise_rad=0.001))
    truth = MujocoRobot(_world())
    robot.step()
    truth.step()
    a, b = robot.read(), truth.read()
    # a mounting tilt turns the IMU's frame: its orientation, gyro and accelerometer alike
    Rm = pin.rpy.rpyToMatrix(*tilt, 0.0)
    gyro = Rm.T @ (np.asarray(b.imu_state.gyroscope, float) + bias)
    assert np.asarray(a.imu_state.gyroscope, float) == pytest.approx(gyro, abs=1e-6)
    assert np.asarray(a.imu_state.accelerometer, float) == pytest.approx(
        Rm.T @ np.asarray(b.imu_state.accelerometer, float), abs=1e-4)
    qa, qb = (pin.Quaternion(*np.roll(s.imu_state.quaternion.astype(float), -1)) for s in (a, b))
    angle = qb.angularDistance(qa)
    assert angle == pytest.approx(np.hypot(*tilt), rel=0.02)
    dq = np.asarray(a.motor_state.q[robot._motor] - b.motor_state.q[truth._motor], float)
    assert 0.0005 < dq.std() < 0.002


def test_a_perturbation_is_refused_on_a_robot_and_default_scenarios_have_none():
    scn = load_scenario("scenarios/walk_velocity.yaml")
    assert not scn.sim.perturb.active
    scn = load_scenario("scenarios/walk_velocity.yaml", ["sim.perturb.torso_payload_kg=2"])
    assert scn.sim.perturb.active and scn.sim.perturb.torso_payload_kg == 2.0
    with pytest.raises(Exception, match="motor_latency_steps"):
        load_scenario("scenarios/walk_velocity.yaml", ["sim.perturb.motor_latency_steps=50"])


def test_robustness_finds_each_breaking_point_and_writes_its_table(tmp_path, monkeypatch):
    """A stand-in walk whose success depends on the perturbation it is given: the payload breaks it from 5 kg
    (seeds 0-3 fail there), nothing else does; the table and the breaking points say exactly that."""
    from g1_stack import runner
    from g1_stack.cli import main

    def fake(scn, seed, out_dir, **kw):
        p = scn.sim.perturb
        ok = not (p.torso_payload_kg >= 5.0 and seed < 4)
        return {"seed": seed, "success": ok, "fell": not ok and seed < 2,
                "vel_tracking_rms": 0.05 + 0.01 * p.torso_payload_kg}

    monkeypatch.setitem(runner.TASK_RUNNERS, "walk", fake)
    out = tmp_path / "rb"
    assert main(["robustness", "scenarios/walk_velocity.yaml", "--seeds", "0:10", "--out", str(out), "--jobs", "1",
                 "--only", "torso_payload_kg,foot_friction", "--profile", "stress"]) == 0
    import json
    res = json.loads((out / "robustness.json").read_text())
    assert res["perturbations"]["torso_payload_kg"]["breaking_point"] == 5.0
    assert res["perturbations"]["foot_friction"]["breaking_point"] is None
    rows = res["perturbations"]["torso_payload_kg"]["rows"]
    assert [r["success_rate"] for r in rows] == [1.0, 1.0, 0.6, 0.6]
    assert rows[1]["error_mean"] == pytest.approx(0.08)
    assert res["profile_result"]["success_rate"] == 1.0  # the stress profile's payload is 3 kg
    text = (out / "robustness.md").read_text()
    assert "| torso_payload_kg | 1: 1.00 (0.00) | 3: 1.00 (0.00) | 5: 0.60 (0.20) | 8: 0.60 (0.20) | 5 |" in text
    assert (out / "robustness.png").is_file()
    assert main(["robustness", "scenarios/walk_velocity.yaml", "--seeds", "0:10", "--out", str(tmp_path / "ub"),
                 "--jobs", "1", "--only", "torso_payload_kg", "--until-break"]) == 0
    rows = json.loads((tmp_path / "ub" / "robustness.json").read_text())["perturbations"]["torso_payload_kg"]["rows"]
    assert [r["magnitude"] for r in rows] == [1.0, 3.0, 5.0]  # 8 kg is past the breaking point: not run
    assert "| 5: 0.60 (0.20) | not run | 5 |" in (tmp_path / "ub" / "robustness.md").read_text()
    assert main(["robustness", "scenarios/walk_velocity.yaml", "--seeds", "0:2", "--out", str(out), "--only",
                 "mass"]) == 2
    from g1_stack.robustness import format_breaking_points

    table = format_breaking_points({"full": res, "until_break": json.loads((tmp_path / "ub" / "robustness.json")
                                                                           .read_text())})
    assert "| torso_payload_kg | 5 | 5 |" in table and "| foot_friction | holds through 0.3 | not run |" in table


def test_com_offset_joint_friction_and_the_camera_change_the_simulator_only():
    nominal, w = _world(), _world()
    perturb_world(w, PerturbConfig(link_com_offset_m=0.01, joint_frictionloss_nm=0.5, camera_offset_m=0.004,
                                   camera_tilt_rad=0.02), seed=2)
    d = w.model.body_ipos - nominal.model.body_ipos
    moved = np.abs(d).max(axis=1) > 0
    assert np.abs(d).max() <= 0.01 and moved.sum() >= 29 and _robot_mass(w.model) == pytest.approx(
        _robot_mass(nominal.model))
    extra = w.model.dof_frictionloss - nominal.model.dof_frictionloss
    assert np.allclose(extra[6:35], 0.5) and np.allclose(extra[:6], 0.0)  # robot joints only, not the free base
    cam = w.model.camera(C.HEAD_CAMERA).id
    assert np.abs(w.model.cam_pos[cam] - nominal.model.cam_pos[cam]).max() <= 0.004
    qa, qb = (pin.Quaternion(*np.roll(m.cam_quat[cam], -1)) for m in (w.model, nominal.model))
    assert qb.angularDistance(qa) == pytest.approx(0.02, rel=1e-6)


def test_driver_errors_torque_constant_derating_and_gain_mismatch():
    def applied(perturb, kp=0.0, tau=2.0):  # 2 N m: below every motor's limit (the wrists' is 5)
        robot = MujocoRobot(_world(), perturb=perturb, noise_seed=3)
        cmd = LowCmd()
        i = robot._motor
        cmd.motor_cmd.mode[i] = 1
        cmd.motor_cmd.tau[i] = tau
        cmd.motor_cmd.kp[i] = kp
        cmd.motor_cmd.q[i] = robot.data.qpos[robot._qadr] + 0.01
        robot.write(cmd)
        robot.step()
        return robot, robot._tau_applied.copy()

    _, base = applied(PerturbConfig())
    r, scaled = applied(PerturbConfig(torque_scale_pct=10.0))
    assert np.allclose(scaled, base * r._tau_scale) and np.all(np.abs(r._tau_scale - 1) <= 0.1)
    r, capped = applied(PerturbConfig(torque_limit_derate_pct=50.0), tau=1e4)
    assert np.allclose(np.abs(capped), 0.5 * np.array([C.JOINTS[m].tau_max_nm for m in r._motor]))
    _, gain0 = applied(PerturbConfig(), kp=100.0, tau=0.0)
    r, gain = applied(PerturbConfig(gain_scale_pct=20.0), kp=100.0, tau=0.0)
    assert np.allclose(gain, gain0 * r._gain_scale, atol=1e-9) and np.all(np.abs(r._gain_scale - 1) <= 0.2)


@pytest.mark.parametrize("tilt", [(0.0, 0.0), (0.01, 0.01), (0.03, -0.02), (0.06, 0.0)])
def test_leg_odometry_measures_the_imu_mount_from_lowstate_alone(tilt):
    """Standing flat at the start, the odometry measures an IMU mounting tilt it is never told (LowState only):
    within 0.5 mrad of the drawn one, and its orientation estimate is the unperturbed robot's. A tilt beyond
    ``MAX_MOUNT_TILT_RAD`` is measured but not applied (the soles are taken not to stand on a level floor)."""
    from control.estimation import MAX_MOUNT_TILT_RAD
    from control.estimation import LegOdometry

    robots = [MujocoRobot(_world(), perturb=PerturbConfig(imu_tilt_bias_rad=t) if any(t) else None)
              for t in (tilt, (0.0, 0.0))]
    for r in robots:
        for _ in range(3):
            r.step()
    est = []
    for r in robots:
        odo = LegOdometry(build_pin_model(), r.world.joints)
        st = r.read()
        odo.reset(st, (0.0, 0.0, 0.0))
        est.append((odo.mount, odo.update(st), odo.mount_tilt_rad))
    (M, e, measured), (M0, e0, _) = est
    if np.hypot(*tilt) > MAX_MOUNT_TILT_RAD:
        assert np.all(M == np.eye(3)) and measured == pytest.approx(np.hypot(*tilt), abs=1e-3)
        return
    err = pin.log3(M.T @ pin.rpy.rpyToMatrix(*tilt, 0.0))
    assert np.linalg.norm(err) < 5e-4
    Ra, Rb = (pin.Quaternion(np.asarray(x.q[3:7], float)).toRotationMatrix() for x in (e, e0))  # xyzw
    assert np.linalg.norm(pin.log3(Ra.T @ Rb)) < 5e-4
    assert np.asarray(e.v[3:6]) == pytest.approx(np.asarray(e0.v[3:6]), abs=1e-3)
