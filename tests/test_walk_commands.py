"""Walking, the command layer: the ruckig command limiter, the path follower (kinematic unicycle), random command
sequences."""

from pathlib import Path

import numpy as np
import pytest

from control.locomotion import gait as G
from control.locomotion.commands import CommandLimiter, CommandLimits, PathFollower, PathFollowerConfig

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"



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


def test_random_command_sequences_respect_their_limits_and_seed():
    """Drawn sequences: the same seed gives the same sequence, commands stay within their kind's limits, pushes have
    the set magnitude, fall inside the sequence and are push_gap_s apart; bad specs name the field."""
    from g1_stack.scenario import RandomCommands, load_scenario
    from models.config import ConfigError, from_dict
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
            from_dict(RandomCommands, bad, "random_commands")
