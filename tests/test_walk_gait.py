"""Walking, the gait: footsteps realise the command, timing at speed, stopping squares the feet, the ZMP reference
stays on the support."""

import numpy as np
import pytest

from control.locomotion import gait as G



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


@pytest.mark.parametrize("cmd,t_in", [((0.3, 0.0, 0.0), 0.0), ((0.2, 0.1, 0.4), 0.037), ((0.0, 0.0, 0.0), 0.01)])
def test_zmp_preview_is_the_schedule_sampled_one_by_one(cmd, t_in):
    """The preview's samples per phase in one array operation against sampling ``zmp_at`` one time at a time and
    stepping the phases by hand."""
    cmd = np.asarray(cmd, float)
    p, phases = _walk_schedule(cmd, 3)
    dt, n = 0.01, 161
    for ph in phases:
        want, cur, t = [], ph, t_in
        while len(want) < n:
            if cur.kind == "stand":
                want.append(cur.zmp0)
            elif t < cur.dur - 1e-9:
                want.append(cur.zmp_at(t))
                t += dt
            else:
                t -= cur.dur
                cur = G.next_phase(cur, G.feet_after(cur), cmd, p)
        assert np.allclose(G.zmp_preview(ph, t_in, cmd, p, dt, n), np.array(want), atol=1e-12)


def test_zmp_preview_kept_phases_follow_changes_of_the_phase_and_command():
    """The phases kept between previews (``PhaseChain``) against a fresh preview: as the swing runs and step timing
    shortens it, when step adjustment moves its target, when the command changes, and on the next phase."""
    cmd = np.array([0.3, 0.0, 0.0])
    p, phases = _walk_schedule(cmd, 6)
    ss = next(ph for ph in phases if ph.kind == "ss")
    chain, dt, n = G.PhaseChain(), 0.01, 161

    def same(ph, t_in, c):
        kept = G.zmp_preview(ph, t_in, c, p, dt, n, chain)
        assert np.array_equal(kept, G.zmp_preview(ph, t_in, c, p, dt, n))
        return kept

    first = same(ss, 0.0, cmd)
    same(ss, 0.05, cmd)
    ss.dur -= 0.02  # step timing
    same(ss, 0.1, cmd)
    ss.swing_to = ss.swing_to + np.array([0.05, 0.02, 0.0])  # step adjustment
    moved = same(ss, 0.0, cmd)
    assert not np.allclose(moved[-40:], first[-40:])  # the later footholds moved with it
    same(ss, 0.1, np.array([0.1, 0.1, 0.2]))
    same(G.next_phase(ss, G.feet_after(ss), cmd, p), 0.0, cmd)
