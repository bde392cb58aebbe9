"""Walking, the CoM plan and the swing: LIPM and DCM in closed form against integration, the DCM plan of the
footsteps' ZMP against its closed form and against moving a foothold, the DCM error in the stance sole's frame."""

import dataclasses

import numpy as np
import pytest

from control.locomotion import dcm
from control.locomotion import gait as G
from control.locomotion.swing import swing_point

from tests.test_walk_gait import _walk_schedule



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


def test_swing_trajectory_ends_and_starts_at_rest():
    p0, p1 = np.array([0.0, 0.1, 0.0]), np.array([0.2, 0.12, 0.3])
    pos, yaw, vel, _, _ = swing_point(p0, p1, 0.0, 0.5, 0.06)
    assert np.allclose(pos, [0, 0.1, 0]) and np.allclose(vel, 0)
    pos, yaw, vel, _, _ = swing_point(p0, p1, 0.5, 0.5, 0.06)
    assert np.allclose(pos, [0.2, 0.12, 0]) and np.isclose(yaw, 0.3) and np.allclose(vel, 0)
    pos, *_ = swing_point(p0, p1, 0.25, 0.5, 0.06)
    assert np.isclose(pos[2], 0.06)
