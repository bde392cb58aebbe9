"""Walking: LIPM preview control and DCM closed forms, the gait schedule, the command limiter,
the path follower (kinematic unicycle), and short closed-loop walks checked against ground
truth (the controller itself only reads LowState)."""

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from control.locomotion import dcm
from control.locomotion import gait as G
from control.locomotion.commands import CommandLimiter, CommandLimits, PathFollower, PathFollowerConfig
from control.locomotion.preview import LipmPreview, preview_gains
from control.locomotion.swing import swing_point
from models.config import ConfigError
from models.g1 import constants as C

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


# ---------------------------------------------------------------- LIPM / DCM / preview


def test_lipm_closed_form_matches_integration():
    w = dcm.omega(0.66)
    c0, v0, p = np.array([0.02, -0.01]), np.array([0.1, 0.05]), np.array([0.0, 0.0])
    xi0 = dcm.dcm(c0, v0, w)
    c, v, dt = c0.copy(), v0.copy(), 1e-5
    for _ in range(int(0.4 / dt)):
        v += w**2 * (c - p) * dt
        c += v * dt
    assert np.allclose(dcm.com_after(c0, xi0, p, w, 0.4), c, atol=1e-4)
    assert np.allclose(dcm.dcm_after(xi0, p, w, 0.4), dcm.dcm(c, v, w), atol=1e-3)


def test_preview_control_tracks_a_zmp_step_and_settles_the_com():
    g = preview_gains(0.01, 0.66)
    pv = LipmPreview(g, np.zeros(2))
    N = len(g.Gd)
    zs = []
    for k in range(400):
        ref = np.array([[0.1 if k + j >= 100 else 0.0, -0.05 if k + j >= 150 else 0.0] for j in range(N + 1)])
        pv.step(ref)
        zs.append(pv.zmp())
    zs = np.array(zs)
    # the ZMP follows the reference (after the step, within 5 mm) and the CoM comes to rest on it
    assert np.all(np.abs(zs[110:, 0] - 0.1) < 0.005)
    assert np.allclose(pv.x[0], [0.1, -0.05], atol=1e-3) and np.allclose(pv.x[1], 0.0, atol=1e-3)
    # the CoM starts moving *before* the ZMP step: that is the preview
    assert zs[95, 0] < 0.0 + 1e-3 and pv is not None


def test_swing_trajectory_ends_and_starts_at_rest():
    p0, p1 = np.array([0.0, 0.1, 0.0]), np.array([0.2, 0.12, 0.3])
    pos, yaw, vel, _, _ = swing_point(p0, p1, 0.0, 0.5, 0.06)
    assert np.allclose(pos, [0, 0.1, 0]) and np.allclose(vel, 0)
    pos, yaw, vel, _, _ = swing_point(p0, p1, 0.5, 0.5, 0.06)
    assert np.allclose(pos, [0.2, 0.12, 0]) and np.isclose(yaw, 0.3) and np.allclose(vel, 0)
    pos, *_ = swing_point(p0, p1, 0.25, 0.5, 0.06)
    assert np.isclose(pos[2], 0.06)


# ---------------------------------------------------------------- gait schedule


def _walk_schedule(cmd, n_phases=40):
    p = G.GaitParams()
    feet = {"left": np.array([0.0, 0.1185, 0.0]), "right": np.array([0.0, -0.1185, 0.0])}
    ph = G.Phase("stand", np.inf, G.mid(feet), G.mid(feet), feet=feet)
    phases = []
    for _ in range(n_phases):
        ph = G.next_phase(ph, G.feet_after(ph), np.asarray(cmd, float), p)
        phases.append(ph)
    return p, phases


@pytest.mark.parametrize("cmd", [(0.3, 0.0, 0.0), (0.0, 0.2, 0.0), (0.0, 0.0, 0.5), (0.2, 0.1, 0.2), (0.6, 0.0, 0.0),
                                 (0.55, 0.0, 0.0)])
def test_footsteps_realise_the_commanded_velocity(cmd):
    p, phases = _walk_schedule(cmd)
    ss = [ph for ph in phases if ph.kind == "ss"]
    # mean over 10 steps in steady state, in the start heading frame (small angles for the turn); the time they take
    # summed from the phases themselves (the single support is shorter above 0.5 m/s)
    a, b = ss[4], ss[14]
    ia, ib = (next(i for i, ph in enumerate(phases) if ph is x) for x in (a, b))
    t_step = sum(ph.dur for ph in phases[ia:ib]) / 10
    mid_a = 0.5 * (a.feet["left"][:2] + a.feet["right"][:2])
    mid_b = 0.5 * (b.feet["left"][:2] + b.feet["right"][:2])
    yaw_a = a.feet["left"][2] + 0.5 * G.wrap(a.feet["right"][2] - a.feet["left"][2])
    yaw_b = b.feet["left"][2] + 0.5 * G.wrap(b.feet["right"][2] - b.feet["left"][2])
    T = 10 * t_step
    assert G.wrap(yaw_b - yaw_a) / T == pytest.approx(cmd[2], abs=0.02)
    if cmd[2] == 0.0:
        v = (mid_b - mid_a) / T
        want = np.array(cmd[:2])
        want[1] = np.sign(want[1]) * min(abs(want[1]), p.max_lateral_extra_m / (2 * t_step))  # documented clip
        assert np.allclose(v, want, atol=0.01)
    for ph in ss:  # feet never cross and keep at least the nominal width
        st, sw = ph.feet[ph.to], ph.swing_to
        rel = G.rot(st[2]).T @ (sw[:2] - st[:2])
        assert G.SIGN[G.OTHER[ph.to]] * rel[1] >= p.width_m - 0.02


def test_single_support_shortens_only_above_the_default_speed_limit():
    p = G.GaitParams()
    lo, hi = p.fast_speed_m_s
    for vx in (0.0, 0.3, lo, -lo):  # up to fast_speed_m_s[0] (0.5, the default command limit) nothing changes
        assert p.single_support_for(np.array([vx, 0.2, 0.5])) == p.single_support_s
    assert p.single_support_for(np.array([hi, 0.0, 0.0])) == pytest.approx(p.fast_single_support_s)
    assert p.single_support_for(np.array([2.0, 0.0, 0.0])) == pytest.approx(p.fast_single_support_s)
    mid = p.single_support_for(np.array([0.5 * (lo + hi), 0.0, 0.0]))
    assert mid == pytest.approx(0.5 * (p.single_support_s + p.fast_single_support_s))
    _, phases = _walk_schedule((0.6, 0.0, 0.0))
    assert {round(ph.dur, 9) for ph in phases if ph.kind == "ss"} == {p.fast_single_support_s}


@pytest.mark.parametrize("field, value", [("fast_speed_m_s", [0.6, 0.5]), ("fast_speed_m_s", [0.5]),
                                          ("fast_single_support_s", 0.0), ("single_support_s", -0.1)])
def test_gait_timing_options_are_checked(field, value):
    from models.config import ConfigError, from_dict

    with pytest.raises(ConfigError, match=field):
        from_dict(G.GaitParams, {field: value}, "walking.gait")


def test_stopping_squares_the_feet_and_ends_standing():
    p, phases = _walk_schedule((0.3, 0.0, 0.0), 12)
    ph = phases[-1]
    for _ in range(8):
        ph = G.next_phase(ph, G.feet_after(ph), np.zeros(3), p)
        if ph.kind == "stand":
            break
    assert ph.kind == "stand"
    assert G.is_square(ph.feet, p)
    assert np.allclose(ph.zmp0, G.mid(ph.feet))


def test_zmp_preview_stays_on_the_support():
    p = G.GaitParams()
    feet = {"left": np.array([0.0, 0.1185, 0.0]), "right": np.array([0.0, -0.1185, 0.0])}
    ph = G.Phase("stand", np.inf, G.mid(feet), G.mid(feet), feet=feet)
    ph = G.next_phase(ph, feet, np.array([0.3, 0, 0]), p)
    z = G.zmp_preview(ph, 0.0, np.array([0.3, 0, 0]), p, 0.01, 300)
    assert np.allclose(z[0], [0.0, 0.0])
    # every sample lies on the segment hull of the footsteps: |y| <= half width
    assert np.all(np.abs(z[:, 1]) <= 0.1185 + 1e-9)
    assert np.all(np.diff(z[:, 0]) >= -1e-9)  # forward walking: the ZMP never goes back


def test_dcm_plan_of_a_zmp_step_is_the_closed_form_dcm():
    """The ZMP at 0 until T, then at p: the only bounded DCM is xi(0) = p exp(-omega T) (xi_dot = omega (xi - p)
    backwards from rest on p), and the plan's CoM follows the LIPM with its ZMP on the reference."""
    from control.locomotion.dcm_plan import DcmPlan

    w, dt, N = dcm.omega(0.66), 0.01, 160
    plan = DcmPlan(dt, w, N, np.zeros(2))
    p = np.array([0.1, -0.05])
    for K in (0, 20, 45):
        ref = np.array([p if k >= K else np.zeros(2) for k in range(N + 1)])
        assert np.allclose(plan.dcm_of(ref), p * np.exp(-w * K * dt), atol=1e-12)
    # run it: CoM continuous, c_dot = omega (xi - c), c_ddot = omega^2 (c - z) (finite differences), settles on p
    cs, zs = [], []
    for k in range(400):
        ref = np.array([p if k + j >= 100 else np.zeros(2) for j in range(N + 1)])
        plan.step(ref)
        for sub in range(5):
            x = plan.sample(sub * 0.002)
            cs.append(x.copy())
            zs.append(plan.z.copy())
    cs, zs = np.array(cs), np.array(zs)
    h = 0.002
    assert np.abs(np.diff(cs[:, 0], axis=0)).max() < 0.2 * h + 1e-9  # no jumps (speed < 0.2 m/s here)
    fd_v = (cs[2:, 0] - cs[:-2, 0]) / (2 * h)
    assert np.allclose(fd_v, cs[1:-1, 1], atol=2e-3)
    fd_a = (cs[2:, 1] - cs[:-2, 1]) / (2 * h)
    inner = np.ones(len(fd_a), bool)
    inner[4::5] = inner[3::5] = False  # across a period boundary c_dot may kink (the plan's DCM is re-read)
    assert np.allclose(fd_a[inner], cs[1:-1, 2][inner], atol=2e-2)
    assert np.allclose(cs[:, 0] - cs[:, 2] / w**2, zs, atol=1e-9)  # its ZMP is the reference's, exactly
    assert np.allclose(cs[-1, 0], p, atol=1e-3) and np.allclose(cs[-1, 1], 0.0, atol=1e-3)
    assert cs[95 * 5, 0, 0] > 0.005  # the CoM starts toward the step before the ZMP moves


def test_dcm_plan_landing_sensitivity_matches_moving_the_gaits_foothold():
    """Moving the swing foot's target by delta moves the DCM of the gait's ZMP reference (the touchdown ramp and
    every later footstep, planned from the landed foot) by s delta, s = ``landing_sensitivity``."""
    from control.locomotion.dcm_plan import DcmPlan

    p = G.GaitParams()
    cmd = np.array([0.3, 0.0, 0.0])
    _, phases = _walk_schedule(tuple(cmd), 6)
    ph = next(x for x in phases[3:] if x.kind == "ss")
    w, dt, N = dcm.omega(0.66), 0.01, 160
    plan = DcmPlan(dt, w, N, np.zeros(2))
    for t_in in (0.05, 0.15, 0.3):
        base = plan.dcm_of(G.zmp_preview(ph, t_in, cmd, p, dt, N + 1))
        moved = dataclasses.replace(ph, swing_to=ph.swing_to + np.array([0.03, -0.02, 0.0]))
        shifted = plan.dcm_of(G.zmp_preview(moved, t_in, cmd, p, dt, N + 1))
        s = plan.landing_sensitivity(ph.dur - t_in, p.double_support_s)
        assert 0.05 < s < 1.0
        assert np.allclose(shifted - base, s * np.array([0.03, -0.02]), atol=2e-4), (t_in, shifted - base, s)


# ---------------------------------------------------------------- command layer


def test_command_limiter_respects_velocity_acceleration_and_jerk_limits():
    lim = CommandLimits(max_vx_m_s=0.5, max_vy_m_s=0.2, max_wz_rad_s=0.6, max_acc=(0.5, 0.4, 1.0), max_jerk=(2, 2, 4))
    cl = CommandLimiter(0.002, lim)
    out = []
    for k in range(3000):
        target = (1.0, -1.0, 2.0) if k < 1500 else (-0.5, 0.3, -0.1)
        out.append(cl.update(target))
    out = np.array(out)
    assert np.all(out[:, 0] <= 0.5 + 1e-6) and np.all(out[:, 0] >= lim.min_vx_m_s - 1e-6)
    assert np.all(np.abs(out[:, 1]) <= 0.2 + 1e-6) and np.all(np.abs(out[:, 2]) <= 0.6 + 1e-6)
    acc = np.diff(out, axis=0) / 0.002
    assert np.all(np.abs(acc) <= np.array(lim.max_acc) * 1.001 + 1e-6)
    jerk = np.diff(acc, axis=0) / 0.002
    assert np.all(np.abs(jerk) <= np.array(lim.max_jerk) * 1.01 + 1e-3)
    assert np.allclose(out[1499], [0.5, -0.2, 0.6], atol=1e-3)  # reached the clipped targets
    assert np.allclose(out[-1], [-0.3, 0.2, -0.1], atol=1e-3)


def test_command_limiter_speeds_up_slower_past_the_fast_speed_and_slows_down_at_the_full_limit():
    """Past ``fast_vx_m_s`` the forward command rises at ``fast_max_acc_x_m_s2`` (the jerk limit anticipated: the
    lower limit is reached by that speed), slowing down keeps ``max_acc``; the jerk limit holds through the switch.
    Closed form: from 0.45 to 0.7 m/s at 0.3 m/s^2 takes at least 0.25 / 0.3 s."""
    lim = CommandLimits(max_vx_m_s=1.0, fast_vx_m_s=0.45, fast_max_acc_x_m_s2=0.3)
    cl = CommandLimiter(0.002, lim)
    out = np.array([cl.update((0.7 if k < 2500 else 0.0, 0.0, 0.0)) for k in range(4000)])[:, 0]
    acc = np.diff(out) / 0.002
    jerk = np.diff(acc) / 0.002
    assert np.all(np.abs(jerk) <= 4.0 * 1.01 + 1e-3)
    assert np.all(acc[out[1:] > 0.45] <= 0.3 + 4.0 * 0.002 + 1e-6)  # the lower limit (within a tick of jerk) from there on
    assert acc.max() == pytest.approx(1.0, abs=1e-3)  # ... and the full one below it
    t_fast, t_top = np.argmax(out >= 0.45) * 0.002, np.argmax(out >= 0.7 - 1e-4) * 0.002
    assert 0.25 / 0.3 <= t_top - t_fast <= 0.25 / 0.3 + 0.1
    assert acc.min() == pytest.approx(-1.0, abs=1e-3)  # slowing down at the full limit
    stop = out[2500:]
    assert np.argmax(stop <= 1e-4) * 0.002 < 0.7 / 1.0 + 0.3  # 0.7 m/s at 1 m/s^2 + the jerk ramps (0.25 s)
    # off (0) is the plain limiter; below the switch-in speed nothing changes
    plain = CommandLimiter(0.002, CommandLimits(max_vx_m_s=1.0, fast_vx_m_s=0.0))
    ref = np.array([plain.update((0.7, 0.0, 0.0)) for _ in range(2500)])[:, 0]
    low = ref < cl.fast_on_vx - 1e-9
    assert np.allclose(out[:2500][low], ref[low]) and cl.fast_on_vx < 0.45
    a, b = CommandLimiter(0.002, lim), CommandLimiter(0.002, CommandLimits(max_vx_m_s=1.0, fast_vx_m_s=0.0))
    assert np.allclose([a.update((0.3, 0.1, 0.2)) for _ in range(1000)], [b.update((0.3, 0.1, 0.2)) for _ in range(1000)])


def test_command_limiter_survives_the_lowered_limit_meeting_a_time_synchronised_ramp():
    """walk_random seed 4's commands (as the walk task passed them): turning at -0.333 rad/s, then 0.362 m/s forward.
    Ruckig synchronises the axes in time, so vx crosses the switch-in speed at 0.448 m/s^2, under max_acc, 0.025 m/s
    short of its target, and braking that onto the target under the lowered 0.3 raised in ruckig and stopped the
    run. The limiter holds the current acceleration for such a period: no error, every limit still holds, and the
    target is reached."""
    seg = [((0.0, 0.0, 0.0), 500), ((0.489, 0.0, 0.0), 1706), ((0.473, 0.0, 0.0), 2080), ((0.0, 0.0, 0.51), 2084),
           ((0.0, 0.0, 0.0), 1835), ((0.0, 0.0, -0.339), 1701), ((0.0, 0.0, -0.557), 1955), ((0.0, 0.0, -0.333), 1595),
           ((0.362, 0.0, 0.0), 1000)]
    cl = CommandLimiter(0.002, CommandLimits())
    out = np.array([cl.update(c) for c, n in seg for _ in range(n)])
    assert cl.fast_fallbacks >= 1  # the case is the one that raised
    acc = np.diff(out, axis=0) / 0.002
    assert np.all(np.abs(acc) <= np.array(cl.lim.max_acc) * 1.001 + 1e-6)
    assert np.all(np.abs(np.diff(acc, axis=0)) / 0.002 <= 4.0 * 1.01 + 1e-3)
    assert np.allclose(out[-1], [0.362, 0.0, 0.0], atol=1e-4)


def test_command_limiter_rejects_non_finite_commands_and_rate_limits_where_ruckig_cannot_plan():
    """A NaN or inf component keeps that component's previous target (counted, the others follow the command); a
    period ruckig fails on (forced here) moves each axis by at most max_acc x dt toward the target (counted), and
    ruckig picks up from there: the limiter never raises into the physics loop."""
    from ruckig import RuckigError

    cl = CommandLimiter(0.002, CommandLimits())
    for _ in range(500):
        cl.update((0.3, 0.0, 0.2))
    out = np.array([cl.update((np.nan, 0.1, np.inf)) for _ in range(1000)])
    assert cl.rejected == 1000 and np.all(np.isfinite(out))
    assert np.allclose(out[-1], [0.3, 0.1, 0.2], atol=1e-4)  # vx, wz held at their last targets; vy followed
    real = cl.otg.update
    calls = {"n": 0}

    def failing(inp, outp):
        calls["n"] += 1
        if calls["n"] <= 50:
            raise RuckigError("forced")
        return real(inp, outp)

    cl.otg = type("Otg", (), {"update": staticmethod(failing)})()
    v0 = cl.value.copy()
    out = np.array([cl.update((0.0, 0.0, 0.0)) for _ in range(1500)])
    assert cl.fallbacks == 50
    steps = np.abs(np.diff(np.vstack([v0, out[:50]]), axis=0))
    assert np.allclose(steps, np.minimum(np.array(CommandLimits().max_acc) * 0.002, np.abs(v0)), atol=1e-9)
    assert np.all(np.abs(np.diff(out, axis=0)) <= np.array(CommandLimits().max_acc) * 0.002 * 1.001 + 1e-9)
    assert np.allclose(out[-1], 0.0, atol=1e-4)
    assert cl.counters() == {"rejected": 1000, "fast_fallbacks": 0, "fallbacks": 50}


def _unicycle(follower, x=0.0, y=0.0, yaw=0.0, dt=0.02, t_max=60.0, lag_s=0.3):
    v = np.zeros(3)
    traj = []
    for _ in range(int(t_max / dt)):
        cmd = follower.command(x, y, yaw)
        v += (cmd - v) * min(1.0, dt / lag_s)  # a walking robot follows its command with a lag
        c, s = np.cos(yaw), np.sin(yaw)
        x += (c * v[0] - s * v[1]) * dt
        y += (s * v[0] + c * v[1]) * dt
        yaw += v[2] * dt
        traj.append((x, y, yaw))
        if follower.done and np.linalg.norm(v) < 1e-3:
            break
    return np.array(traj)


def test_path_follower_reaches_the_goal_and_stops_kinematic_unicycle():
    pts = np.array([[0.0, 0.0], [0.6, 0.75], [1.8, 0.75], [2.2, 0.0], [1.0, -1.0]])
    cfg = PathFollowerConfig(goal_tolerance_m=0.06)
    f = PathFollower(pts, cfg)
    traj = _unicycle(f)
    assert f.done
    assert np.linalg.norm(traj[-1, :2] - pts[-1]) < 0.1
    # it stays near the polyline (cross-track error) and never sped above cruise
    d = [min(_seg_dist(p, pts[i], pts[i + 1]) for i in range(len(pts) - 1)) for p in traj[:, :2]]
    assert max(d) < 0.25
    assert np.all(np.abs(np.diff(traj[:, :2], axis=0)).sum(axis=1) / 0.02 <= cfg.cruise_speed_m_s * 1.5)


def test_path_follower_takes_the_distance_short_by_the_stopping_lead():
    """With the measured velocity, the follower commands what it would at the distance left after stop_lead_s of
    travel toward the goal, stops that much earlier, and ignores motion away from the goal."""
    pts = np.array([[0.0, 0.0], [1.0, 0.0]])
    cfg = PathFollowerConfig(goal_tolerance_m=0.06, stop_lead_s=0.35)
    for x, v in ((0.5, 0.3), (0.8, 0.2), (0.9, 0.1)):
        ahead = PathFollower(pts, cfg).command(x, 0.0, 0.0, np.array([v, 0.0]))
        shorter = PathFollower(pts, cfg).command(x + cfg.stop_lead_s * v, 0.0, 0.0)
        np.testing.assert_allclose(ahead, shorter, atol=1e-12)
        away = PathFollower(pts, cfg).command(x, 0.0, 0.0, np.array([-v, 0.05]))
        np.testing.assert_allclose(away, PathFollower(pts, cfg).command(x, 0.0, 0.0), atol=1e-12)
    f = PathFollower(pts, cfg)  # 0.1 m out at 0.2 m/s: 0.03 m left after the lead, inside the tolerance
    assert np.any(f.command(0.9, 0.0, 0.0)) and not f.done
    np.testing.assert_array_equal(f.command(0.9, 0.0, 0.0, np.array([0.2, 0.0])), np.zeros(3))
    assert f.done


def test_path_follower_aligns_final_heading():
    f = PathFollower(np.array([[0.0, 0.0], [1.0, 0.0]]), PathFollowerConfig(align_final_heading=True), final_heading=1.2)
    traj = _unicycle(f)
    assert np.linalg.norm(traj[-1, :2] - [1.0, 0.0]) < 0.12
    assert abs(G.wrap(traj[-1, 2] - 1.2)) < 0.15


def _seg_dist(p, a, b):
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / (ab @ ab), 0, 1)
    return float(np.linalg.norm(p - (a + s * ab)))


# ---------------------------------------------------------------- closed loop (ground truth checks)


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
            est = ctrl.odometry._last.q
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
            adjusted = max(adjusted, float(np.linalg.norm(ctrl.swing_offset)))
        robot.advance(0.002)
        mon.update(robot.data)
        if vel_err is not None and t >= 1.0:
            R = robot.data.xmat[1].reshape(3, 3)  # the pelvis (truth), to take the estimate to the world
            vel_err.append((t, *(R @ ctrl.odometry._last.v[:3] - robot.data.qvel[:3])[:2]))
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
    """With ``step_adjust_rate_m_s`` the pushed walk's adjusted swing target moves no faster than the limit (without
    it, it jumps by more than that in a tick: the sideways-push test above), and the push is still survived. Step
    timing off: landing sooner, the rate-limited target does not get as far (0.017 m)."""
    from control.locomotion.walking import WalkingConfig

    robot, mon, x_push, move, adj = _pushed_walk(flat_world, WalkingConfig(step_adjust_rate_m_s=0.5, step_timing=False))
    assert adj > 0.02, "the push moved a swing target"
    assert move <= 0.5 * 0.002 + 1e-9
    assert not mon.fell and robot.data.qpos[0] - x_push > 0.5


def test_slew_gated_base_velocity_reads_a_pushed_walk_closer_to_the_truth(flat_world):
    """A stance sole that rocks or rolls on its edge moves its centre, which the kinematic velocity takes for base
    motion: after a push, spikes of 1-3 m/s (walk_random seed 69) that the accelerometer does not feel. Gated
    (``base_vel_slew_m_s2``: the accelerometer's prediction, pulled toward the kinematics by at most 10 m/s^2), the
    controller's own estimate in the pushed walk is closer to the simulator's truth: the worst error in the 1.5 s
    after the push and the RMS over the walk at least 3 times smaller (measured: 3.76 -> 0.32 and 0.42 -> 0.062
    m/s)."""
    from control.locomotion.walking import WalkingConfig

    def errors(slew):
        log = []
        robot, mon, x_push, _, _ = _pushed_walk(flat_world, WalkingConfig(base_vel_slew_m_s2=slew), log)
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
    same push is survived (measured: the same at 4.0 and 4.2 s, to the left and to the right; 0.3 m/s, which the
    walker before the upper-body inverse dynamics needed a step for, no longer does)."""
    fell = {}
    for k_step in (0.0, 0.3):
        fell[k_step] = _pushed_walk_metrics(tmp_path / f"k{k_step}", [{"vx": 0.3, "vy": 0, "wz": 0, "duration_s": 4.5}],
                                            4.0, (0.0, 0.35), [f"walking.k_step={k_step}"])["fell"]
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
    """Standing, pushed 0.45 m/s forward or backward: the ankle alone (``capture_dcm_m`` off) lets the robot fall
    (ground truth); with the capture step it steps and stands again. (scripts/push_sweep.py --vx 0 --phases 2: 0.45
    m/s survived 4/8 without it, 8/8 with it; 0.55 m/s 8/8 with it, 0.7 m/s 0/8.)"""
    commands = [{"vx": 0, "vy": 0, "wz": 0, "duration_s": 7}]
    for dv in ((0.45, 0.0), (-0.45, 0.0)):
        off = _pushed_walk_metrics(tmp_path / f"off{dv[0]}", commands, 4.0, dv, ["walking.capture_dcm_m=[0,0]"])
        on = _pushed_walk_metrics(tmp_path / f"on{dv[0]}", commands, 4.0, dv, [])
        assert off["fell"] and off["capture_steps"] == 0, (dv, off["fell"])
        assert not on["fell"] and on["capture_steps"] >= 1 and on["steps"] >= 1, (dv, on["capture_steps"])


def test_step_timing_lands_sooner_by_the_closed_form_and_keeps_the_swing_continuous(flat_world):
    """Step timing: where the landing is clipped to |allowed| of the |asked| offset, the rest of the swing is
    ln(|asked| / |allowed|) / omega shorter than the nominal schedule (a DCM error growing as exp(omega t) is that
    much smaller at touchdown), never below its floors and never longer than it already is; the time warp keeps the
    swing's progress, so the swing foot's reference does not jump (swing_point at the old and new clocks). With
    ``step_timing_max_speed_m_s`` it acts only at planar command speeds up to that."""
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingConfig, WalkingController

    cfg = WalkingConfig(step_timing=True)
    ctrl = WalkingController(build_pin_model(), flat_world.joints, 0.002, cfg)
    w = dcm.omega(cfg.com_height_m)
    T = cfg.gait.single_support_s
    z = np.zeros(2)

    def swing(t_in, dur=T, asked=(0.10, 0.0), allowed=(0.08, 0.0), planned=T):
        ph = G.Phase("ss", dur, z, z, to="left", swing_from=np.array([0.0, -0.237, 0.0]),
                     swing_to=np.array([0.2, -0.2, 0.1]), planned_dur=planned)
        ctrl.t_in = t_in
        before = swing_point(ph.swing_from, ph.swing_to, ctrl.t_in, ph.dur, 0.06)[0]
        ctrl._land_sooner(ph, np.array(asked), np.array(allowed))
        after = swing_point(ph.swing_from, ph.swing_to, ctrl.t_in, ph.dur, 0.06)[0]
        np.testing.assert_allclose(after, before, atol=1e-12)
        assert ctrl.t_in / ph.dur == pytest.approx(t_in / dur)
        return ph.dur - ctrl.t_in

    assert swing(0.1) == pytest.approx(T - 0.1 - np.log(1.25) / w)  # 0.25 s left -> 0.192 s
    assert swing(0.1, allowed=(0.095, 0.0)) == pytest.approx(T - 0.1)  # 5 mm short: under the 1 cm deficit
    assert swing(0.1, asked=(0.0, -0.05), allowed=(0.0, 0.0)) == pytest.approx(
        (1 - 0.1 / T) * cfg.min_swing_s)  # nothing fits (inward): as soon as the shortest swing allows
    assert swing(0.27) == pytest.approx(cfg.min_swing_left_s)  # late in the swing: the last floor
    assert swing(0.05, dur=0.2) == pytest.approx(0.15)  # already shorter than asked: never lengthened
    # the nominal is the swing's own planned duration (a quick step planned at speed), not the current command's
    fast = cfg.gait.fast_single_support_s
    ctrl.command = np.zeros(3)
    assert swing(0.1, dur=fast, allowed=(0.09, 0.0), planned=fast) == pytest.approx(
        fast - 0.1 - np.log(0.1 / 0.09) / w)
    # step_timing_max_speed_m_s: above the commanded planar speed it acts at, the swing keeps its schedule
    ctrl.cfg.step_timing_max_speed_m_s = 0.35
    ctrl.command = np.array([0.3, 0.2, 0.0])  # 0.36 m/s
    assert swing(0.1) == pytest.approx(T - 0.1)
    ctrl.command = np.array([0.3, 0.19, 0.5])  # 0.355 m/s: still over
    assert swing(0.1) == pytest.approx(T - 0.1)
    ctrl.command = np.array([0.2, -0.2, 0.8])  # 0.283 m/s (the turn rate does not count)
    assert swing(0.1) == pytest.approx(T - 0.1 - np.log(1.25) / w)


@pytest.mark.slow
def test_step_timing_survives_half_metre_per_second_pushes_the_walker_without_it_falls_on(tmp_path):
    """Walking at 0.3 m/s, a 0.5 m/s push to the left at 4.2 s or to the right at 4.5 s: without step timing the
    landing cannot go as far as the DCM error asks and the walker falls (ground truth); landing sooner it survives
    both. (scripts/push_sweep.py --dv 0.5, 36 push times and directions, on the eleventh session's defaults: 28
    survived with it, 24 without; ninth session's walker 22 against 19; sixteenth session's, 34 against 28. On by
    default since then, below 0.35 m/s: ungated it fell more on random sequences, control/locomotion/README.md.)
    Measured with the CoP allowed into the sole's corners
    (cop_corner_cut 0, the walker before the fourteenth session): on the cut 0.5 the left push at 4.2 s falls with
    step timing too, on the default 0.3 both do (where step timing survives the other 34 of 36)."""
    commands = [{"vx": 0.3, "vy": 0, "wz": 0, "duration_s": 6}, {"vx": 0, "vy": 0, "wz": 0, "duration_s": 1}]
    fell = {}
    for timing in (False, True):
        for t_s, dv in ((4.2, (0.0, 0.5)), (4.5, (0.0, -0.5))):
            fell[timing, t_s] = _pushed_walk_metrics(tmp_path / f"{timing}_{t_s}", commands, t_s, dv,
                                                     [f"walking.step_timing={str(timing).lower()}",
                                                      "walking.cop_corner_cut=0"])["fell"]
    assert fell == {(False, 4.2): True, (False, 4.5): True, (True, 4.2): False, (True, 4.5): False}, fell


def test_step_adjustment_reach_is_an_ellipse_in_the_stance_soles_frame(flat_world):
    """The adjusted landing stops on the ellipse of half axes (step_adjust_max_reach_m along the stance sole,
    step_adjust_max_reach_across_m across it), checked in the sole's own frame; inside it the offset is kept whole,
    and a nominal landing outside the ellipse grows it to pass through the nominal (so the offset may only take
    it back in)."""
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingConfig, WalkingController

    rx, ry = 0.31, 0.40
    ctrl = WalkingController(build_pin_model(), flat_world.joints, 0.002,
                             WalkingConfig(step_adjust_max_reach_m=rx, step_adjust_max_reach_across_m=ry))
    yaw = 0.7
    st = np.array([0.3, -0.1, yaw])
    R = G.rot(yaw)
    ph = G.Phase("ss", 0.35, st[:2], st[:2], to="right", feet={"right": st, "left": st})
    for nominal, off in (((0.05, 0.237), (0.0, 0.3)), ((0.05, 0.237), (0.3, 0.0)), ((0.2, 0.25), (0.2, 0.2))):
        ctrl.swing_nominal = np.array([*(st[:2] + R @ np.array(nominal)), yaw])
        off_w = R @ np.array(off)
        t = ctrl._reach_share(ph, off_w)
        land = R.T @ (ctrl.swing_nominal[:2] + t * off_w - st[:2])  # in the sole's frame
        assert 0.0 < t < 1.0
        assert (land[0] / rx) ** 2 + (land[1] / ry) ** 2 == pytest.approx(1.0)
    ctrl.swing_nominal = np.array([*(st[:2] + R @ np.array([0.05, 0.237])), yaw])
    assert ctrl._reach_share(ph, R @ np.array([0.02, 0.05])) == 1.0  # inside: whole
    big = np.array([0.35, 0.1])  # the nominal itself outside: no further out, but back in whole
    ctrl.swing_nominal = np.array([*(st[:2] + R @ big), yaw])
    assert ctrl._reach_share(ph, R @ np.array([0.05, 0.0])) == 0.0
    assert ctrl._reach_share(ph, R @ np.array([-0.05, 0.0])) == 1.0


def test_the_commanded_cop_is_kept_off_the_soles_corners(flat_world):
    """cop_corner_cut: the CoP clipped to the sole's support patch less its corners, |u| + |v| <= 2 - cut in the
    patch's half sizes (u, v), checked in the (yawed) sole's frame against the nearest point of that octagon found by
    brute force over a grid (in u, v); a CoP inside it is kept, cut 0 is the plain rectangle, and the cut fades out
    linearly over the gait's fast-walking speeds."""
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingConfig, WalkingController

    center, yaw = np.array([0.4, -0.2]), 0.6
    R = G.rot(yaw)
    rng = np.random.default_rng(3)
    g = np.linspace(-1.0, 1.0, 801)
    U, V = np.meshgrid(g, g)
    for cut in (0.5, 0.8):
        ctrl = WalkingController(build_pin_model(), flat_world.joints, 0.002, WalkingConfig(cop_corner_cut=cut))
        ctrl._sole_pose = lambda side: (center, yaw)
        half = ctrl.cfg.cop_half_m
        inside = np.abs(U) + np.abs(V) <= 2.0 - cut
        grid = np.stack([U[inside], V[inside]], axis=1)
        for _ in range(20):  # in the patch, past the cut
            uv = rng.uniform(1.0 - cut / 2.0, 1.0, 2) * rng.choice([-1.0, 1.0], 2)
            got = R.T @ (ctrl._clip_to_sole(center + R @ (uv * half), "left") - center) / half
            best = grid[np.argmin(np.sum((grid - uv) ** 2, axis=1))]
            assert np.abs(got).sum() == pytest.approx(2.0 - cut)
            assert got == pytest.approx(best, abs=4e-3), (uv, got, best)
        far = ctrl._clip_to_sole(center + R @ np.array([1.0, -1.0]), "left")  # far past a corner
        assert R.T @ (far - center) == pytest.approx((1.0 - cut / 2.0) * half * np.array([1.0, -1.0]))
        p = center + R @ (np.array([0.9, 0.05]) * half)  # inside the octagon: kept
        assert ctrl._clip_to_sole(p, "left") == pytest.approx(p)
    # over the fast-walking speeds (0.5 -> 0.6 m/s forward) the cut fades out
    lo, hi = ctrl.cfg.gait.fast_speed_m_s
    for vx, k in ((0.5 * (lo + hi), 1.0 - cut / 4.0), (hi, 1.0), (0.8, 1.0)):
        ctrl.command = np.array([vx, 0.0, 0.0])
        fast = ctrl._clip_to_sole(center + R @ np.array([1.0, -1.0]), "left")
        assert R.T @ (fast - center) == pytest.approx(k * half * np.array([1.0, -1.0])), vx
    ctrl = WalkingController(build_pin_model(), flat_world.joints, 0.002, WalkingConfig(cop_corner_cut=0.0))
    ctrl._sole_pose = lambda side: (center, yaw)
    corner = ctrl._clip_to_sole(center + R @ np.array([1.0, 1.0]), "right")
    assert R.T @ (corner - center) == pytest.approx(ctrl.cfg.cop_half_m)
    with pytest.raises(ConfigError, match="cop_corner_cut"):
        WalkingConfig(cop_corner_cut=1.5).validate("walking")


@pytest.mark.slow
def test_a_cop_kept_off_the_soles_corners_stops_the_stance_sole_turning_after_a_push(tmp_path):
    """walk_random seed 30's first 11 s (walking, turning, then a stop pushed 0.3 m/s sideways at 9.42 s): with the
    CoP allowed into the sole's corners (cop_corner_cut 0) the recovery steps stand on one contact sphere and the
    stance soles turn, the base yaw rate and the feet's slip (ground truth) well past the done limits; with the
    default cut the robot stands the push out. (Measured: yaw-rate RMS 0.244 against 0.069 on the default 0.3 and
    0.067 on 0.5, slip 0.132 against 0.021 and 0.016 m; walk_random 0-99 mean yaw-rate RMS 0.079 -> 0.069 on 0.5.)
    Both on the lateral step gain it was measured with (k_step_across 0: k_step): with the default 0.5 the recovery
    steps take more of the sideways error and this push leaves the CoP off the corners without the cut too
    (yaw-rate RMS 0.086)."""
    commands = [{"vx": 0.265, "vy": 0.133, "wz": -0.257, "duration_s": 3.06},
                {"vx": 0.217, "vy": -0.112, "wz": 0.371, "duration_s": 3.51},
                {"vx": 0.0, "vy": 0.0, "wz": 0.0, "duration_s": 4.43}]
    gain = ["walking.k_step_across=0"]
    corner = _pushed_walk_metrics(tmp_path / "corner", commands, 9.42, (0.065, -0.293),
                                  gain + ["walking.cop_corner_cut=0"])
    cut = _pushed_walk_metrics(tmp_path / "cut", commands, 9.42, (0.065, -0.293), gain)
    assert not corner["fell"] and not cut["fell"]
    assert corner["yaw_rate_tracking_rms"] > 0.15 and corner["foot_slip_m"] > 0.08, corner
    assert cut["yaw_rate_tracking_rms"] < 0.10 and cut["foot_slip_m"] < 0.05, cut


def _step_adjuster(flat_world, **cfg_kw):
    """A walking controller in single support on the right sole (yaw 0.4), mid-swing, with the DCM plan set up for
    ``_adjust_step_dcm`` (step timing off: the swing's clock stays put); returns it, the phase, the sole's rotation
    and the plan's landing sensitivity s."""
    from control.kinematics import build_pin_model
    from control.locomotion.dcm import omega
    from control.locomotion.dcm_plan import DcmPlan
    from control.locomotion.walking import WalkingConfig, WalkingController

    cfg = WalkingConfig(k_step=0.3, max_step_adjust_m=0.12, step_adjust_max_reach_m=0.0, step_timing=False, **cfg_kw)
    ctrl = WalkingController(build_pin_model(), flat_world.joints, 0.002, cfg)
    ctrl.preview = DcmPlan(cfg.preview_dt_s, omega(cfg.com_height_m), 160, np.zeros(2))
    yaw = 0.4
    st = np.array([0.3, -0.1, yaw])
    ph = G.Phase("ss", 0.35, st[:2], st[:2], to="right", feet={"right": st, "left": st})
    ctrl.t_in, ctrl.turn = 0.1, 0.0
    s = ctrl.preview.landing_sensitivity(ph.dur - ctrl.t_in, cfg.gait.double_support_s)
    return ctrl, ph, G.rot(yaw), s


def _adjusted_offset(ctrl, ph, R, e_sole) -> np.ndarray:
    """The landing offset (in the stance sole's frame) ``_adjust_step_dcm`` gives a DCM error e_sole (same frame)."""
    st = ph.feet[ph.to]
    ctrl.swing_nominal = np.array([*(st[:2] + R @ np.array([0.05, 0.237])), st[2]])
    ctrl.swing_offset = np.zeros(2)
    ctrl.e_xi_filt = R @ np.asarray(e_sole, float)
    ctrl._adjust_step_dcm(ph)
    return R.T @ ctrl.swing_offset


def test_step_adjustment_behind_the_plan_takes_its_own_gain_and_cap(flat_world):
    """com_plan=dcm, no turn, the reach not binding: a DCM error behind the stance sole's forward axis moves the
    landing by k_step_back x (the error past the deadband) / s, capped at max_step_adjust_back_m; one ahead or
    across by k_step, capped at max_step_adjust_m (s the plan's landing sensitivity), in the sole's own frame. Over
    the gait's fast-walking speeds the gain behind fades to k_step_back_fast (0: k_step). (k_step_across 0: across
    by k_step too; its own gain has its own test.)"""
    ctrl, ph, R, s = _step_adjuster(flat_world, k_step_back=1.0, max_step_adjust_back_m=0.25, k_step_across=0.0)
    db = np.asarray(ctrl.cfg.step_adjust_deadband_xy_m)
    for e_sole, k, cap in (((-0.10, 0.0), 1.0, 0.25), ((0.10, 0.0), 0.3, 0.12), ((-0.30, 0.0), 1.0, 0.25),
                           ((0.0, 0.09), 0.3, 0.12), ((-0.09, 0.06), np.array([1.0, 0.3]), 0.25)):
        e = np.asarray(e_sole)
        got = _adjusted_offset(ctrl, ph, R, e)
        want = k * np.sign(e) * np.maximum(np.abs(e) - db, 0.0) / s
        if np.linalg.norm(want) > cap:
            want *= cap / np.linalg.norm(want)
        assert np.allclose(got, want, atol=1e-9), (e_sole, got, want)
        assert np.linalg.norm(got) > 0.0
    # over the fast-walking speeds (0.5 -> 0.6 m/s forward) the gain behind fades linearly to k_step_back_fast
    lo, hi = ctrl.cfg.gait.fast_speed_m_s
    for fast, k_fast in ((0.45, 0.45), (0.0, 0.3), (1.0, 1.0)):
        ctrl.cfg.k_step_back_fast = fast
        for vx, k in ((lo, 1.0), (0.5 * (lo + hi), 0.5 * (1.0 + k_fast)), (hi, k_fast), (0.8, k_fast)):
            ctrl.command = np.array([vx, 0.0, 0.0])
            assert _adjusted_offset(ctrl, ph, R, (-0.10, 0.0)) == pytest.approx([-k * 0.04 / s, 0.0], abs=1e-9), (
                fast, vx, k)


def test_step_adjustment_across_the_sole_takes_its_own_gain(flat_world):
    """k_step_across replaces k_step for the error across the stance sole only (past the deadband, / s); along and
    behind keep theirs, and 0 is k_step."""
    ctrl, ph, R, s = _step_adjuster(flat_world, k_step_back=0.6, k_step_across=0.7, max_step_adjust_back_m=0.25)
    db = np.asarray(ctrl.cfg.step_adjust_deadband_xy_m)
    for e_sole, k in (((0.0, 0.07), 0.7), ((0.0, -0.06), 0.7), ((0.08, 0.05), np.array([0.3, 0.7])),
                      ((-0.08, -0.05), np.array([0.6, 0.7]))):
        e = np.asarray(e_sole)
        want = k * np.sign(e) * np.maximum(np.abs(e) - db, 0.0) / s
        assert np.linalg.norm(want) < 0.12  # below the cap
        assert _adjusted_offset(ctrl, ph, R, e) == pytest.approx(want, abs=1e-9), e_sole
    plain, ph, R, s = _step_adjuster(flat_world, k_step_across=0.0)
    assert _adjusted_offset(plain, ph, R, (0.0, 0.07)) == pytest.approx([0.0, 0.3 * 0.03 / s], abs=1e-9)


@pytest.mark.slow
def test_a_backward_push_while_walking_needs_the_stronger_backward_step(tmp_path):
    """Walking 0.3 m/s forward, pushed 0.5 m/s backward at 4.2 s: with the forward gain and cap behind the plan too
    (k_step 0.3, 0.12 m) the steps only shorten to beside the stance foot while the DCM error grows, and the robot
    falls (ground truth); with the default k_step_back 0.6 / max_step_adjust_back_m 0.25 it steps back and walks on.
    (scripts/push_sweep.py --dv 0.5: backward pushes 3/9 survived without, 9/9 with.)"""
    commands = [{"vx": 0.3, "vy": 0, "wz": 0, "duration_s": 6}]
    off = _pushed_walk_metrics(tmp_path / "off", commands, 4.2, (-0.5, 0.0),
                               ["walking.k_step_back=0", "walking.max_step_adjust_back_m=0"])
    on = _pushed_walk_metrics(tmp_path / "on", commands, 4.2, (-0.5, 0.0), [])
    assert off["fell"] and not on["fell"], (off["fell"], on["fell"])


def test_walking_bench_quick(tmp_path):
    import json

    from g1_stack.tasks.walk_bench import format_walking_bench, run_walking_bench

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

    from g1_stack.tasks.walk_bench import _mean_vel, format_walking_bench

    tr = {"t": np.arange(0.0, 3.0, 0.002), "v": np.tile([0.6, 0.0, 0.0], (1500, 1))}
    assert _mean_vel(tr, 1.0, 2.0) == pytest.approx([0.6, 0.0, 0.0])
    assert _mean_vel(tr, 6.0, 11.0) is None  # the run ended at 3 s
    rung = {"command": 0.7, "fell": True, "fall_time_s": 3.75, "achieved": None}
    ok = {"command": 0.6, "fell": False, "fall_time_s": None, "achieved": 0.581}
    res = {"runs": 2, "forward": {"max_held": 0.6, "max_tracked": 0.4, "unit": "m/s", "hold_s": 10.0,
                                  "rungs": [ok, rung]}}
    text = format_walking_bench(json.loads(json.dumps(res, allow_nan=False)))
    assert "0.6->+0.58" in text and "0.7 fell at 3.8 s" in text and "nan" not in text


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
        ik = WalkingIK(m, WalkingIkConfig(angmom_cost=cost, torso_yaw_cost=5.0, angmom_arms_only=arms_only))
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


def test_random_command_sequences_respect_their_limits_and_seed():
    """Drawn sequences: the same seed gives the same sequence, commands stay within their kind's limits, pushes have
    the set magnitude, fall inside the sequence and are push_gap_s apart; bad specs name the field."""
    from models.config import ConfigError
    from g1_stack.scenario import RandomCommands, load_scenario
    from g1_stack.tasks.walk import draw_sequence

    spec = load_scenario(SCENARIOS / "walk_random.yaml").random_commands
    assert spec.count == 8 and spec.pushes == 2
    a, pa = draw_sequence(spec, 3)
    b, pb = draw_sequence(spec, 3)
    assert a == b and pa == pb
    assert draw_sequence(spec, 4)[0] != a
    for seed in range(30):
        cmds, pushes = draw_sequence(spec, seed)
        assert len(cmds) == 8
        total = sum(c.duration_s for c in cmds)
        for c in cmds:
            assert 3.0 <= c.duration_s <= 4.5
            assert 0.0 <= c.vx <= 0.5 and abs(c.vy) <= 0.2 and abs(c.wz) <= 0.6
        assert len(pushes) == 2
        for p in pushes:
            assert np.hypot(p.dv_mps[0], p.dv_mps[1]) == pytest.approx(0.3, abs=2e-3) and p.dv_mps[2] == 0.0
            assert 2.0 <= p.t_s <= 1.0 + total - 1.0
        assert pushes[1].t_s - pushes[0].t_s >= 4.0
    for bad, field in (({"kinds": ["jump"]}, "kinds"), ({"duration_s": [2.0, 1.0]}, "duration_s"),
                       ({"max_vx": -0.1}, "max_vx"), ({"count": -1}, "count")):
        with pytest.raises(ConfigError, match=field):
            RandomCommands(**bad).validate("random_commands")


def test_dcm_error_in_the_stance_soles_frame_ignores_a_rigid_turn_about_the_sole():
    """A measured DCM that is the reference's turned by the stance sole's yaw slip: no error in the sole's frame;
    in the plan's axes the error is the chord 2 |xi| sin(turn / 2)."""
    xi_ref = np.array([0.05, 0.09])
    for turn in (-0.3, 0.2):
        xi_meas = G.rot(turn) @ xi_ref
        assert np.allclose(dcm.dcm_error(xi_meas, xi_ref, turn), 0.0, atol=1e-12)
        assert np.linalg.norm(dcm.dcm_error(xi_meas, xi_ref)) == pytest.approx(
            2 * np.linalg.norm(xi_ref) * abs(np.sin(turn / 2)), rel=1e-9)
    assert np.allclose(dcm.dcm_error(xi_ref + [0.01, -0.02], xi_ref, 0.0), [0.01, -0.02])


def _arm_error_and_yaw_torque(world, upper_id: bool):
    """0.4 m/s forward, 2.5-4.5 s: the arms' RMS joint error against their reference, and the RMS rate of the
    robot's angular momentum about the vertical through its CoM (MuJoCo's subtree momentum, truth): the yaw torque
    the soles must carry."""
    from control.kinematics import build_pin_model
    from control.locomotion.walking import WalkingConfig, WalkingController
    from g1_stack.robot.mujoco_backend import MujocoRobot

    robot = MujocoRobot(world)
    ctrl = WalkingController(build_pin_model(), world.joints, 0.002, WalkingConfig(upper_id=upper_id))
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
    feed-forward (``upper_id``) the arms track it closer than by the PD alone and the robot's vertical angular
    momentum changes less (measured: arm error 0.040 -> 0.015 rad, yaw torque 5.6 -> 4.4 N m RMS)."""
    err0, tz0 = _arm_error_and_yaw_torque(flat_world, False)
    err1, tz1 = _arm_error_and_yaw_torque(flat_world, True)
    assert err1 * 2.0 < err0, (err1, err0)
    assert tz1 < 0.9 * tz0, (tz1, tz0)
