"""Walking closed loop, checked against the simulator's ground truth (the controller reads LowState only): speeds,
odometry drift, pushes, the velocity estimate, and the walking benchmark."""

from pathlib import Path

import numpy as np
import pytest


SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _walk(world, cmd, walk_s, stand_s=1.0, after_s=1.5, cfg=None):
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingController
    from g1_stack.robot.mujoco_backend import MujocoRobot
    from g1_stack.sim.monitors import ContactMonitor

    robot = MujocoRobot(world)
    ctrl = WalkingController(build_pin_model(), world.joints, 0.002, cfg)
    mon = ContactMonitor(world)
    ctrl.reset(robot.read(), world.scene.robot_start_xy_yaw)
    x0 = robot.data.qpos[:3].copy()
    log = []
    while robot.time_s < stand_s + walk_s + after_s:
        t = robot.time_s
        ctrl.set_command(*(cmd if stand_s <= t < stand_s + walk_s else (0, 0, 0)))
        state = robot.read()  # the controller gets LowState only
        robot.write(ctrl.step(state, t))
        robot.advance(0.002)
        mon.update(robot.data)
        if robot.tick % 10 == 0:
            w, x, y, z = robot.data.qpos[3:7]
            est = ctrl.estimate.q
            log.append((robot.time_s, *robot.data.qpos[:2], np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
                        *est[:2]))
        if mon.fell:
            break
    return robot, ctrl, mon, x0, np.array(log)


def _mean_velocity(log, t0, t1):
    a = np.argmin(np.abs(log[:, 0] - t0))
    b = np.argmin(np.abs(log[:, 0] - t1))
    return (log[b, 1:4] - log[a, 1:4]) / (log[b, 0] - log[a, 0])


def test_walks_forward_at_the_commanded_speed_and_stops(flat_world):
    robot, ctrl, mon, x0, log = _walk(flat_world, (0.25, 0.0, 0.0), 5.0)
    assert not mon.fell
    v = _mean_velocity(log, 3.0, 6.0)  # two full gait cycles after the start transient (truth)
    assert 0.18 <= v[0] <= 0.32 and abs(v[1]) < 0.05
    assert ctrl.steps >= 7
    assert ctrl.standing  # stopped and standing at the end
    assert np.linalg.norm(robot.data.qvel[:2]) < 0.1
    assert mon.max_tilt_rad < 0.15


def test_leg_odometry_drift_while_walking_forward(flat_world):
    """The controller's odometry (LowState + its contact schedule) against ground truth over 3 s of a 0.3 m/s
    command (0.54 m, 5 steps). The stance foot yaws ~0.2 rad per step about its front inner contact (anchored,
    ``odom_contact_point_m``) and, with the DCM error in the sole's frame, creeps ~1 cm forward per step: leg
    kinematics alone (``odom_imu.enabled=false``) were 0.027 m off here, fused with the accelerometer 0.0065 m.
    (Anchoring the sole centre, in the plan-frame walker, drifted 0.025 m; that contact, 0.0045 m.)"""
    _, ctrl, mon, _, log = _walk(flat_world, (0.3, 0.0, 0.0), 3.0, after_s=0.0)
    assert not mon.fell and ctrl.steps >= 5
    err = np.linalg.norm(log[:, 4:6] - log[:, 1:3], axis=1)
    assert np.linalg.norm(log[-1, 1:3] - log[0, 1:3]) > 0.4  # it did walk
    assert err.max() < 0.012, err.max()


def test_walks_sideways_and_turns(flat_world):
    _, _, mon, _, log = _walk(flat_world, (0.0, 0.2, 0.0), 4.2, after_s=0.2)
    assert not mon.fell
    v = _mean_velocity(log, 2.8, 5.2)
    assert 0.12 <= v[1] <= 0.28 and abs(v[0]) < 0.06
    _, _, mon, _, log = _walk(flat_world, (0.0, 0.0, 0.6), 4.2, after_s=0.2)
    assert not mon.fell
    assert 0.45 <= _mean_velocity(log, 2.8, 5.2)[2] <= 0.75


def test_walk_scenarios_load():
    from g1_stack.scenario import load_scenario

    for name in ("walk_velocity", "walk_push", "walk_path"):
        s = load_scenario(SCENARIOS / f"{name}.yaml")
        assert s.task in ("walk", "follow_path")
    s = load_scenario(SCENARIOS / "walk_velocity.yaml")
    assert [c.duration_s for c in s.commands] and all(c.duration_s > 0 for c in s.commands)
    assert load_scenario(SCENARIOS / "walk_push.yaml").pushes


def _pushed_walk(world, cfg=None, vel_err: list | None = None):
    """Walk at 0.3 m/s, pushed 0.3 m/s sideways at 3 s (an instant base velocity change by the simulator), to 6 s.
    Returns the robot, the contact monitor, x at the push and the largest per-tick move of a swing target.
    ``vel_err``: gets (t, the controller's planar base velocity minus the truth) per tick once walking."""
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingController
    from g1_stack.robot.mujoco_backend import MujocoRobot
    from g1_stack.sim.monitors import ContactMonitor

    robot = MujocoRobot(world)
    ctrl = WalkingController(build_pin_model(), world.joints, 0.002, cfg)
    mon = ContactMonitor(world)
    ctrl.reset(robot.read(), world.scene.robot_start_xy_yaw)
    pushed = False
    x_push = None
    last, max_move, adjusted = None, 0.0, 0.0  # the swing target within one swing
    while robot.time_s < 6.0:
        t = robot.time_s
        if t >= 3.0 and not pushed:
            robot.data.qvel[1] += 0.3  # disturbance, world frame
            pushed, x_push = True, float(robot.data.qpos[0])
        ctrl.set_command(*((0.3, 0.0, 0.0) if t >= 1.0 else (0.0, 0.0, 0.0)))
        robot.write(ctrl.step(robot.read(), t))
        ph = ctrl.phase
        if ph.kind == "ss":
            if last is not None and last[0] is ph:
                max_move = max(max_move, float(np.linalg.norm(ph.swing_to[:2] - last[1])))
            last = (ph, ph.swing_to[:2].copy())
            adjusted = max(adjusted, float(np.linalg.norm(ctrl.stepper.offset)))
        robot.advance(0.002)
        mon.update(robot.data)
        if vel_err is not None and t >= 1.0:
            R = robot.data.xmat[1].reshape(3, 3)  # the pelvis (truth), to take the estimate to the world
            vel_err.append((t, *(R @ ctrl.estimate.v[:3] - robot.data.qvel[:3])[:2]))
        if mon.fell:
            break
    return robot, mon, x_push, max_move, adjusted


def test_survives_a_sideways_push_while_walking(flat_world):
    """0.3 m/s sideways push while walking at 0.3 m/s: no fall, and the robot keeps walking forward (ground
    truth)."""
    robot, mon, x_push, move, adjusted = _pushed_walk(flat_world)
    assert not mon.fell
    assert robot.data.qpos[0] - x_push > 0.5  # 3 s at 0.3 m/s: still walking forward
    assert mon.max_tilt_rad < 0.3
    # the reference for the rate-limit test below: with no limit the adjusted target jumps within a tick
    assert adjusted > 0.02 and move > 2 * 0.5 * 0.002, "unlimited, the target jumps"


def test_step_adjustment_rate_limit_bounds_the_swing_targets_motion(flat_world):
    """With ``step_adjust.rate_m_s`` the pushed walk's adjusted swing target moves no faster than the limit (without
    it, it jumps by more than that in a tick: the sideways-push test above), and the push is still survived. Step
    timing off: landing sooner, the rate-limited target does not get as far (0.017 m)."""
    from control.locomotion.step_adjust import StepAdjustConfig
    from control.locomotion.walking import WalkingConfig

    cfg = WalkingConfig(step_adjust=StepAdjustConfig(rate_m_s=0.5, timing=False))
    robot, mon, x_push, move, adj = _pushed_walk(flat_world, cfg)
    assert adj > 0.02, "the push moved a swing target"
    assert move <= 0.5 * 0.002 + 1e-9
    assert not mon.fell and robot.data.qpos[0] - x_push > 0.5


def test_slew_gated_base_velocity_reads_a_pushed_walk_closer_to_the_truth(flat_world):
    """A stance sole that rocks or rolls on its edge moves its centre, which the kinematic velocity takes for base
    motion: after a push, spikes of 1-3 m/s (walk_random seed 69) that the accelerometer does not feel. Gated
    (``estimator.vel_slew_m_s2``: the accelerometer's prediction, pulled toward the kinematics by at most 10 m/s^2), the
    controller's own estimate in the pushed walk is closer to the simulator's truth: the worst error in the 1.5 s
    after the push and the RMS over the walk at least 3 times smaller (measured: 3.76 -> 0.32 and 0.42 -> 0.062
    m/s)."""
    from control.locomotion.estimator import EstimatorConfig
    from control.locomotion.walking import WalkingConfig

    def errors(slew):
        log = []
        robot, mon, x_push, _, _ = _pushed_walk(flat_world, WalkingConfig(estimator=EstimatorConfig(vel_slew_m_s2=slew)),
                                                log)
        assert not mon.fell and robot.data.qpos[0] - x_push > 0.5
        L = np.array(log)
        after = (L[:, 0] >= 3.0) & (L[:, 0] < 4.5)
        norm = np.linalg.norm(L[:, 1:3], axis=1)
        return float(norm[after].max()), float(np.sqrt(np.mean(norm**2)))

    worst_kin, rms_kin = errors(0.0)
    worst, rms = errors(10.0)
    assert worst * 3 < worst_kin, (worst, worst_kin)
    assert rms * 3 < rms_kin, (rms, rms_kin)


@pytest.mark.slow
def test_step_adjustment_on_the_dcm_plan_catches_a_sideways_push_the_ankle_cannot(tmp_path):
    """A 0.35 m/s sideways push while walking at 0.3 m/s is more than the sole's +-1.5 cm of lateral CoP can take:
    without steps the walker falls (ground truth). Step adjustment on the DCM plan puts the swing foot out and the
    same push is survived (measured: the same at 4.0 and 4.2 s, to the left and to the right)."""
    fell = {}
    for k_step in (0.0, 0.3):
        fell[k_step] = _pushed_walk_metrics(tmp_path / f"k{k_step}", [{"vx": 0.3, "vy": 0, "wz": 0, "duration_s": 4.5}],
                                            4.0, (0.0, 0.35), [f"walking.step_adjust.k={k_step}"])["fell"]
    assert fell == {0.0: True, 0.3: False}, fell


def _pushed_walk_metrics(out: Path, commands: list, t_s: float, dv: tuple, overrides: list) -> dict:
    """Run the walk task with ``commands`` and one instant push ``dv`` (x, y) at ``t_s``; its metrics."""
    from models.config import apply_overrides
    from g1_stack.scenario import scenario_from_dict
    from g1_stack.tasks.walk import run_walk

    raw = {"task": "walk", "scene": {"kind": "flat"}, "commands": commands,
           "pushes": [{"t_s": t_s, "dv_mps": [dv[0], dv[1], 0.0]}]}
    scn = scenario_from_dict(apply_overrides(raw, overrides))
    scn.name = "push"
    return run_walk(scn, 0, out)


@pytest.mark.slow
def test_capture_step_out_of_standing_catches_pushes_the_ankle_cannot(tmp_path):
    """Standing, pushed 0.45 m/s forward or backward: the ankle alone (``capture.dcm_m`` off) lets the robot fall
    (ground truth); with the capture step it steps and stands again (over a gait cycle of push times, 0.45 m/s:
    4 of 8 survived without it, 8 of 8 with it; 0.55 m/s 8 of 8 with it, 0.7 m/s none)."""
    commands = [{"vx": 0, "vy": 0, "wz": 0, "duration_s": 7}]
    for dv in ((0.45, 0.0), (-0.45, 0.0)):
        off = _pushed_walk_metrics(tmp_path / f"off{dv[0]}", commands, 4.0, dv, ["walking.capture.dcm_m=[0,0]"])
        on = _pushed_walk_metrics(tmp_path / f"on{dv[0]}", commands, 4.0, dv, [])
        assert off["fell"] and off["capture_steps"] == 0, (dv, off["fell"])
        assert not on["fell"] and on["capture_steps"] >= 1 and on["steps"] >= 1, (dv, on["capture_steps"])


@pytest.mark.slow
def test_step_timing_survives_half_metre_per_second_pushes_the_walker_without_it_falls_on(tmp_path):
    """Walking at 0.3 m/s, a 0.5 m/s push to the left at 4.2 s or to the right at 4.5 s: without step timing the
    landing cannot go as far as the DCM error asks and the walker falls (ground truth); landing sooner it survives
    both. With the CoP allowed into the sole's corners (``cop.corner_cut`` 0), where the two pushes are the ones
    step timing decides; on the default cut they fall either way, among 36 of which step timing survives the other
    34 (``g1-stack bench walking --rungs push_sweep``, docs/walking.md)."""
    commands = [{"vx": 0.3, "vy": 0, "wz": 0, "duration_s": 6}, {"vx": 0, "vy": 0, "wz": 0, "duration_s": 1}]
    fell = {}
    for timing in (False, True):
        for t_s, dv in ((4.2, (0.0, 0.5)), (4.5, (0.0, -0.5))):
            fell[timing, t_s] = _pushed_walk_metrics(tmp_path / f"{timing}_{t_s}", commands, t_s, dv,
                                                     [f"walking.step_adjust.timing={str(timing).lower()}",
                                                      "walking.cop.corner_cut=0"])["fell"]
    assert fell == {(False, 4.2): True, (False, 4.5): True, (True, 4.2): False, (True, 4.5): False}, fell


@pytest.mark.slow
def test_a_cop_kept_off_the_soles_corners_stops_the_stance_sole_turning_after_a_push(tmp_path):
    """walk_random seed 30's first 11 s (walking, turning, then a stop pushed 0.3 m/s sideways at 9.42 s): with the
    CoP allowed into the sole's corners (``cop.corner_cut`` 0) the every-tick walker's (``ik.period_ticks`` 1, the
    10 ms plan: where the cut was chosen) recovery steps stand on one contact sphere and the stance soles turn, the
    base yaw rate and the feet's slip (ground truth) well past the done limits; with the default cut the default
    walker stands the push out. (Measured, every tick: yaw-rate RMS 0.232 against 0.069 with the cut, slip 0.124
    against 0.021 m; the default walker: 0.078 without the cut, 0.068 with it, slip 0.030 and 0.020 m.)
    Both with the lateral step gain equal to the forward one (``step_adjust.k_across`` 0): with the default 0.5 the
    recovery steps take more of the sideways error and this push leaves the CoP off the corners without the cut too
    (yaw-rate RMS 0.086)."""
    commands = [{"vx": 0.265, "vy": 0.133, "wz": -0.257, "duration_s": 3.06},
                {"vx": 0.217, "vy": -0.112, "wz": 0.371, "duration_s": 3.51},
                {"vx": 0.0, "vy": 0.0, "wz": 0.0, "duration_s": 4.43}]
    gain = ["walking.step_adjust.k_across=0"]
    corner = _pushed_walk_metrics(tmp_path / "corner", commands, 9.42, (0.065, -0.293),
                                  gain + ["walking.cop.corner_cut=0", "walking.ik.period_ticks=1",
                                          "walking.com.dt_s=0.01"])
    cut = _pushed_walk_metrics(tmp_path / "cut", commands, 9.42, (0.065, -0.293), gain)
    assert not corner["fell"] and not cut["fell"]
    assert corner["yaw_rate_tracking_rms"] > 0.15 and corner["foot_slip_m"] > 0.08, corner
    assert cut["yaw_rate_tracking_rms"] < 0.10 and cut["foot_slip_m"] < 0.05, cut


@pytest.mark.slow
def test_a_backward_push_while_walking_needs_the_stronger_backward_step(tmp_path):
    """Walking 0.3 m/s forward, pushed 0.5 m/s backward at 4.2 s: with the forward gain and cap behind the plan too
    (``step_adjust.k`` 0.3, ``max_m`` 0.12 m) the steps only shorten to beside the stance foot while the DCM error
    grows, and the robot falls (ground truth); with the default ``k_back`` 0.6 / ``max_back_m`` 0.25 it steps back
    and walks on (backward pushes over a gait cycle: 3 of 9 survived without, 9 of 9 with)."""
    commands = [{"vx": 0.3, "vy": 0, "wz": 0, "duration_s": 6}]
    off = _pushed_walk_metrics(tmp_path / "off", commands, 4.2, (-0.5, 0.0),
                               ["walking.step_adjust.k_back=0", "walking.step_adjust.max_back_m=0"])
    on = _pushed_walk_metrics(tmp_path / "on", commands, 4.2, (-0.5, 0.0), [])
    assert off["fell"] and not on["fell"], (off["fell"], on["fell"])


def test_walking_bench_quick(tmp_path):
    import json

    from g1_stack.bench.walking import format_walking_bench, run_walking_bench

    res = run_walking_bench(tmp_path, quick=True)
    saved = json.loads((tmp_path / "walking_bench.json").read_text())
    assert saved["quick"] is True and saved["runs"] == res["runs"] >= 4
    assert res["forward"]["max_held"] == 0.2 and res["forward"]["rungs"][0]["achieved"] > 0.1
    assert res["push_standing"]["max_survived_all_dirs"] == 0.1
    assert res["nominal"]["fell"] is False and res["real_time_factor"] > 0
    text = format_walking_bench(res)
    assert "forward" in text and "push standing" in text


def test_walking_bench_rung_that_fell_in_the_first_half_has_no_achieved_velocity():
    """A rung that fell before the second half of its hold has no samples to average: its achieved velocity is None
    (valid JSON, no NaN), it is not 'tracked', and the summary says when it fell instead of printing a number."""
    import json

    from g1_stack.bench.walking import _mean_vel, format_walking_bench

    tr = {"t": np.arange(0.0, 3.0, 0.002), "v": np.tile([0.6, 0.0, 0.0], (1500, 1))}
    assert _mean_vel(tr, 1.0, 2.0) == pytest.approx([0.6, 0.0, 0.0])
    assert _mean_vel(tr, 6.0, 11.0) is None  # the run ended at 3 s
    rung = {"command": 0.7, "fell": True, "fall_time_s": 3.75, "achieved": None}
    ok = {"command": 0.6, "fell": False, "fall_time_s": None, "achieved": 0.581}
    res = {"runs": 2, "forward": {"max_held": 0.6, "max_tracked": 0.4, "unit": "m/s", "hold_s": 10.0,
                                  "rungs": [ok, rung]}}
    text = format_walking_bench(json.loads(json.dumps(res, allow_nan=False)))
    assert "0.6->+0.58" in text and "0.7 fell at 3.8 s" in text and "nan" not in text


def test_ik_solved_every_third_tick_keeps_the_every_tick_reference(flat_world):
    """The default ``walking.ik.period_ticks=3`` solves the reference IK every third tick toward the targets where
    they will be by the next solve. Fed the same LowStates as a walk by the every-tick walker (1 s standing, 2.5 s
    at 0.3 m/s turning 0.3 rad/s), its joint targets stay within 8 mrad of that walk's (measured 6.1) and its torques within
    0.5 Nm at the median; the every-tick walker fed them again repeats its own outputs exactly, and so does the
    every-third-tick walker without the solve's preparation on the tick before (``WalkingIK.prepare`` moves work,
    not numbers)."""
    import copy

    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingConfig, WalkingController
    from g1_stack.robot.mujoco_backend import MujocoRobot

    def config(period):
        cfg = WalkingConfig()
        cfg.ik.period_ticks = period
        return cfg

    robot = MujocoRobot(flat_world)
    ctrl = WalkingController(build_pin_model(), flat_world.joints, 0.002, config(1))
    start = robot.read()
    ctrl.reset(start, flat_world.scene.robot_start_xy_yaw)
    states, cmds, outs = [], [], []
    while robot.time_s < 3.5:
        cmd = (0.3, 0.0, 0.3) if robot.time_s >= 1.0 else (0.0, 0.0, 0.0)
        ctrl.set_command(*cmd)
        state = robot.read()
        out = ctrl.step(state, robot.time_s)
        states.append(copy.deepcopy(state))
        cmds.append(cmd)
        outs.append(np.stack([out.motor_cmd.q, out.motor_cmd.tau]).copy())
        robot.write(out)
        robot.advance(0.002)
    assert ctrl.steps >= 3

    def replay(period, prepare=True):
        c = WalkingController(build_pin_model(), flat_world.joints, 0.002, config(period))
        if not prepare:
            c.ik.prepare = lambda: None
        c.reset(start, flat_world.scene.robot_start_xy_yaw)
        res = []
        for st, cmd in zip(states, cmds):
            c.set_command(*cmd)
            o = c.step(st, 0.0)
            res.append(np.stack([o.motor_cmd.q, o.motor_cmd.tau]).copy())
        return np.array(res)

    assert np.abs(replay(1) - np.array(outs)).max() == 0.0
    r3 = replay(3)
    assert WalkingConfig().ik.period_ticks == 3
    d = np.abs(r3 - np.array(outs))
    assert d[:, 0].max() < 8e-3, d[:, 0].max()
    assert np.median(d[:, 1].max(axis=1)) < 0.5, np.median(d[:, 1].max(axis=1))
    assert np.abs(replay(3, prepare=False) - r3).max() == 0.0


def test_solve_phase_keeps_the_ik_off_the_plan_restarts():
    """Every n-th tick solves; with the CoM plan's period a multiple of n (the defaults: 3 and 6 ticks) no solve
    falls on a plan restart (tick 0 of each period) nor on the tick after it, where the solve is prepared."""
    from control.locomotion.dcm_plan import ComPlanConfig
    from control.locomotion.walking import WalkingConfig, solve_phase

    n = WalkingConfig().ik.period_ticks
    plan = round(ComPlanConfig().dt_s / 0.002)
    assert plan % n == 0
    solves = [k for k in range(4 * plan) if k % n == solve_phase(n, plan)]
    assert len(solves) == 4 * plan // n
    assert all(k % plan not in (0, 1) for k in solves) and all(b - a == n for a, b in zip(solves, solves[1:]))
    assert solve_phase(1, plan) == 0  # every tick
    assert solve_phase(3, 5) == 0  # not a multiple: every third tick from the first
