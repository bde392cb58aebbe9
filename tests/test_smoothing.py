"""ruckig smoothing never exceeds its velocity, acceleration and jerk limits."""

import numpy as np

from control.smoothing import JointSmoother, SmoothingConfig, g1_limits


def test_output_respects_limits_and_reaches_target():
    cfg = SmoothingConfig()
    dt = 0.002
    sm = JointSmoother.for_g1(dt, cfg)
    v_max, a_max, j_max = g1_limits(cfg)
    rng = np.random.default_rng(0)
    sm.reset(np.zeros(29))
    prev_a = np.zeros(29)
    for k in range(3000):
        if k % 400 == 0:  # jumpy targets, changed mid-motion
            sm.set_target(rng.uniform(-0.4, 0.4, 29))
        q, dq, ddq = sm.update()
        assert np.all(np.abs(dq) <= v_max * (1 + 1e-6) + 1e-9)
        assert np.all(np.abs(ddq) <= a_max * (1 + 1e-6) + 1e-9)
        assert np.all(np.abs(ddq - prev_a) / dt <= j_max * (1 + 1e-6) + 1e-6)
        prev_a = ddq
    target = rng.uniform(-0.4, 0.4, 29)
    sm.set_target(target)
    for _ in range(2000):
        q, dq, _ = sm.update()
    np.testing.assert_allclose(q, target, atol=1e-6)
    assert sm.finished and sm.errors == 0


def test_targets_outside_joint_limits_are_clipped():
    sm = JointSmoother.for_g1(0.002)
    sm.reset(np.zeros(29))
    sm.set_target(np.full(29, 10.0))
    for _ in range(20000):
        q, _, _ = sm.update()
    from models.g1 import constants as C

    np.testing.assert_allclose(q, [j.q_max_rad for j in C.JOINTS], atol=1e-6)
