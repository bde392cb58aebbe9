"""Walking, the step adjustment stage (``StepAdjuster``) in closed form: the gains and caps along, behind and
across the stance sole, the reach ellipse, step timing."""

import numpy as np
import pytest

from control.locomotion import dcm
from control.locomotion import gait as G
from control.locomotion.dcm_plan import ComPlanConfig, DcmPlan
from control.locomotion.step_adjust import StepAdjustConfig, StepAdjuster
from control.locomotion.swing import swing_point


def test_step_timing_lands_sooner_by_the_closed_form_and_keeps_the_swing_continuous():
    """Step timing: where the landing is clipped to |allowed| of the |asked| offset, the rest of the swing is
    ln(|asked| / |allowed|) / omega shorter than the nominal schedule (a DCM error growing as exp(omega t) is that
    much smaller at touchdown), never below its floors and never longer than it already is; the time warp keeps the
    swing's progress, so the swing foot's reference does not jump (swing_point at the old and new clocks). With
    ``timing_max_speed_m_s`` it acts only at planar command speeds up to that."""
    cfg, gait = StepAdjustConfig(timing=True), G.GaitParams()
    w = dcm.omega(ComPlanConfig().height_m)
    stepper = StepAdjuster(cfg, gait, w, 0.002)
    T = gait.single_support_s
    z = np.zeros(2)
    command = np.zeros(3)

    def swing(t_in, dur=T, asked=(0.10, 0.0), allowed=(0.08, 0.0), planned=T):
        ph = G.Phase("ss", dur, z, z, to="left", swing_from=np.array([0.0, -0.237, 0.0]),
                     swing_to=np.array([0.2, -0.2, 0.1]), planned_dur=planned)
        before = swing_point(ph.swing_from, ph.swing_to, t_in, ph.dur, 0.06)[0]
        t_new = stepper.land_sooner(ph, t_in, np.array(asked), np.array(allowed), command)
        after = swing_point(ph.swing_from, ph.swing_to, t_new, ph.dur, 0.06)[0]
        np.testing.assert_allclose(after, before, atol=1e-12)
        assert t_new / ph.dur == pytest.approx(t_in / dur)
        return ph.dur - t_new

    assert swing(0.1) == pytest.approx(T - 0.1 - np.log(1.25) / w)  # 0.25 s left -> 0.192 s
    assert swing(0.1, allowed=(0.095, 0.0)) == pytest.approx(T - 0.1)  # 5 mm short: under the 1 cm deficit
    assert swing(0.1, asked=(0.0, -0.05), allowed=(0.0, 0.0)) == pytest.approx(
        (1 - 0.1 / T) * cfg.min_swing_s)  # nothing fits (inward): as soon as the shortest swing allows
    assert swing(0.27) == pytest.approx(cfg.min_swing_left_s)  # late in the swing: the last floor
    assert swing(0.05, dur=0.2) == pytest.approx(0.15)  # already shorter than asked: never lengthened
    # the nominal is the swing's own planned duration (a quick step planned at speed), not the current command's
    fast = gait.fast_single_support_s
    assert swing(0.1, dur=fast, allowed=(0.09, 0.0), planned=fast) == pytest.approx(
        fast - 0.1 - np.log(0.1 / 0.09) / w)
    # timing_max_speed_m_s: above the commanded planar speed it acts at, the swing keeps its schedule
    cfg.timing_max_speed_m_s = 0.35
    command[:] = (0.3, 0.2, 0.0)  # 0.36 m/s
    assert swing(0.1) == pytest.approx(T - 0.1)
    command[:] = (0.3, 0.19, 0.5)  # 0.355 m/s: still over
    assert swing(0.1) == pytest.approx(T - 0.1)
    command[:] = (0.2, -0.2, 0.8)  # 0.283 m/s (the turn rate does not count)
    assert swing(0.1) == pytest.approx(T - 0.1 - np.log(1.25) / w)


def test_step_adjustment_reach_is_an_ellipse_in_the_stance_soles_frame():
    """The adjusted landing stops on the ellipse of half axes (max_reach_m along the stance sole, max_reach_across_m
    across it), checked in the sole's own frame; inside it the offset is kept whole, and a nominal landing outside the
    ellipse grows it to pass through the nominal (so the offset may only take it back in)."""
    rx, ry = 0.31, 0.40
    ctrl = StepAdjuster(StepAdjustConfig(max_reach_m=rx, max_reach_across_m=ry), G.GaitParams(), 4.0, 0.002)
    yaw = 0.7
    st = np.array([0.3, -0.1, yaw])
    R = G.rot(yaw)
    ph = G.Phase("ss", 0.35, st[:2], st[:2], to="right", feet={"right": st, "left": st})
    for nominal, off in (((0.05, 0.237), (0.0, 0.3)), ((0.05, 0.237), (0.3, 0.0)), ((0.2, 0.25), (0.2, 0.2))):
        ctrl.nominal = np.array([*(st[:2] + R @ np.array(nominal)), yaw])
        off_w = R @ np.array(off)
        t = ctrl.reach_share(ph, off_w)
        land = R.T @ (ctrl.nominal[:2] + t * off_w - st[:2])  # in the sole's frame
        assert 0.0 < t < 1.0
        assert (land[0] / rx) ** 2 + (land[1] / ry) ** 2 == pytest.approx(1.0)
    ctrl.nominal = np.array([*(st[:2] + R @ np.array([0.05, 0.237])), yaw])
    assert ctrl.reach_share(ph, R @ np.array([0.02, 0.05])) == 1.0  # inside: whole
    big = np.array([0.35, 0.1])  # the nominal itself outside: no further out, but back in whole
    ctrl.nominal = np.array([*(st[:2] + R @ big), yaw])
    assert ctrl.reach_share(ph, R @ np.array([0.05, 0.0])) == 0.0
    assert ctrl.reach_share(ph, R @ np.array([-0.05, 0.0])) == 1.0


class _Adjusting:
    """A step adjuster in single support on the right sole (yaw 0.4), 0.1 s into the swing, on a DCM plan (step
    timing off: the swing's clock stays put), the plan's landing sensitivity s, the command."""

    def __init__(self, **cfg_kw):
        cfg = StepAdjustConfig(**{"k": 0.3, "max_m": 0.12, "max_reach_m": 0.0, "timing": False, **cfg_kw})
        com = ComPlanConfig()
        self.gait = G.GaitParams()
        self.stepper = StepAdjuster(cfg, self.gait, dcm.omega(com.height_m), 0.002)
        self.plan = DcmPlan(com.dt_s, dcm.omega(com.height_m), 160, np.zeros(2))
        st = np.array([0.3, -0.1, 0.4])
        self.ph = G.Phase("ss", 0.35, st[:2], st[:2], to="right", feet={"right": st, "left": st})
        self.R = G.rot(0.4)
        self.s = self.plan.landing_sensitivity(self.ph.dur - 0.1, self.gait.double_support_s)
        self.command = np.zeros(3)

    @property
    def cfg(self):
        return self.stepper.cfg

    def offset(self, e_sole) -> np.ndarray:
        """The landing offset (in the stance sole's frame) for a DCM error e_sole (same frame)."""
        st = self.ph.feet[self.ph.to]
        self.ph.swing_to = np.array([*(st[:2] + self.R @ np.array([0.05, 0.237])), st[2]])
        self.stepper.new_swing(self.ph)
        self.stepper.adjust(self.ph, 0.1, self.plan, self.R @ np.asarray(e_sole, float), 0.0, self.command)
        return self.R.T @ self.stepper.offset


def test_step_adjustment_behind_the_plan_takes_its_own_gain_and_cap():
    """No turn, the reach not binding: a DCM error behind the stance sole's forward axis moves the landing by k_back x
    (the error past the deadband) / s, capped at max_back_m; one ahead or across by k, capped at max_m (s the plan's
    landing sensitivity), in the sole's own frame. Over the gait's fast-walking speeds the gain behind fades to
    k_back_fast (0: k). (k_across 0: across by k too; its own gain has its own test.)"""
    a = _Adjusting(k_back=1.0, max_back_m=0.25, k_across=0.0)
    s, db = a.s, np.asarray(a.cfg.deadband_m)
    for e_sole, k, cap in (((-0.10, 0.0), 1.0, 0.25), ((0.10, 0.0), 0.3, 0.12), ((-0.30, 0.0), 1.0, 0.25),
                           ((0.0, 0.09), 0.3, 0.12), ((-0.09, 0.06), np.array([1.0, 0.3]), 0.25)):
        e = np.asarray(e_sole)
        got = a.offset(e)
        want = k * np.sign(e) * np.maximum(np.abs(e) - db, 0.0) / s
        if np.linalg.norm(want) > cap:
            want *= cap / np.linalg.norm(want)
        assert np.allclose(got, want, atol=1e-9), (e_sole, got, want)
        assert np.linalg.norm(got) > 0.0
    # over the fast-walking speeds (0.5 -> 0.6 m/s forward) the gain behind fades linearly to k_back_fast
    lo, hi = a.gait.fast_speed_m_s
    for fast, k_fast in ((0.45, 0.45), (0.0, 0.3), (1.0, 1.0)):
        a.cfg.k_back_fast = fast
        for vx, k in ((lo, 1.0), (0.5 * (lo + hi), 0.5 * (1.0 + k_fast)), (hi, k_fast), (0.8, k_fast)):
            a.command[:] = (vx, 0.0, 0.0)
            assert a.offset((-0.10, 0.0)) == pytest.approx([-k * 0.04 / s, 0.0], abs=1e-9), (fast, vx, k)


def test_step_adjustment_across_the_sole_takes_its_own_gain():
    """k_across replaces k for the error across the stance sole only (past the deadband, / s); along and behind keep
    theirs, and 0 is k."""
    a = _Adjusting(k_back=0.6, k_across=0.7, max_back_m=0.25)
    s, db = a.s, np.asarray(a.cfg.deadband_m)
    for e_sole, k in (((0.0, 0.07), 0.7), ((0.0, -0.06), 0.7), ((0.08, 0.05), np.array([0.3, 0.7])),
                      ((-0.08, -0.05), np.array([0.6, 0.7]))):
        e = np.asarray(e_sole)
        want = k * np.sign(e) * np.maximum(np.abs(e) - db, 0.0) / s
        assert np.linalg.norm(want) < 0.12  # below the cap
        assert a.offset(e) == pytest.approx(want, abs=1e-9), e_sole
    plain = _Adjusting(k_across=0.0)
    assert plain.offset((0.0, 0.07)) == pytest.approx([0.0, 0.3 * 0.03 / plain.s], abs=1e-9)
