"""Whole-body IK: converges on reachable targets made by forward kinematics, reports
unreachable ones with the closest feasible pose, keeps feet fixed and stays collision-free."""

import mujoco
import numpy as np
import pytest

from control.ik import IkConfig, PreGraspIK
from g1_stack.sim.world import place_robot
from models.g1 import constants as C


def _stand(world):
    d = mujoco.MjData(world.model)
    place_robot(world, d)
    return d


def _palm(model, qpos, hand):
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    s = model.site(C.PALM_SITES[hand]).id
    return d.site_xpos[s].copy(), d.site_xmat[s].reshape(3, 3).copy(), d


@pytest.mark.parametrize("seed", range(6))
def test_converges_on_random_reachable_targets(flat_world, seed):
    """Targets are palm poses of random arm configurations (reachable by construction)."""
    m = flat_world.model
    d = _stand(flat_world)
    rng = np.random.default_rng(seed)
    hand = "right" if seed % 2 else "left"
    q_goal = d.qpos.copy()
    joints = C.RIGHT_ARM_JOINTS if hand == "right" else C.LEFT_ARM_JOINTS
    for name in joints:
        a = m.joint(name).qposadr[0]
        lo, hi = m.jnt_range[m.joint(name).id]
        q_goal[a] = np.clip(q_goal[a] + rng.uniform(-0.5, 0.5), lo + 0.05, hi - 0.05)
    p_t, R_t, _ = _palm(m, q_goal, hand)
    cfg = IkConfig(approach_back_m=0.0, approach_up_m=0.0, pos_tol_m=0.005)
    res = PreGraspIK(m, hand, cfg).solve(d.qpos.copy(), p_t, R_t)
    assert res.reachable, res.reason
    assert res.pos_error_m <= cfg.pos_tol_m and res.ori_error_rad <= cfg.ori_tol_rad
    p, R, dd = _palm(m, res.qpos, hand)  # independent recomputation from the returned qpos
    assert np.linalg.norm(p - p_t) <= cfg.pos_tol_m + 1e-9
    # feet did not move (hard equality constraints)
    d0 = _stand(flat_world)
    for s in ("left", "right"):
        sid = m.site(C.FOOT_SITES[s]).id
        np.testing.assert_allclose(dd.site_xpos[sid], d0.site_xpos[sid], atol=2e-3)


@pytest.mark.parametrize("hand, offset", [("right", (0.08, 0.0, 0.05)), ("left", (0.10, 0.03, 0.10)),
                                          ("right", (0.12, -0.04, 0.0)), ("left", (0.15, 0.0, 0.15))])
def test_arms_and_waist_ik_reaches_with_pelvis_and_legs_exactly_where_they_were(flat_world, hand, offset):
    """body="arms_and_waist" (rt/arm_sdk: the robot's controller owns the legs): the palm moved forward, up or out
    from where it stands is reached, and every iterate keeps the floating base and the leg joints at their start."""
    m = flat_world.model
    d = _stand(flat_world)
    p0, R0, _ = _palm(m, d.qpos, hand)
    p_t = p0 + np.array(offset)
    cfg = IkConfig(approach_back_m=0.0, approach_up_m=0.0, pos_tol_m=0.005, body="arms_and_waist")
    res = PreGraspIK(m, hand, cfg).solve(d.qpos.copy(), p_t, R0)
    assert res.reachable, res.reason
    p, _, _ = _palm(m, res.qpos, hand)  # independent recomputation from the returned qpos
    assert np.linalg.norm(p - p_t) <= cfg.pos_tol_m + 1e-9
    legs = [m.joint(n).qposadr[0] for n in C.LEG_JOINTS]
    for q in res.path:
        np.testing.assert_allclose(q[:7], d.qpos[:7], atol=1e-9)  # the pelvis pose
        np.testing.assert_allclose(q[legs], d.qpos[legs], atol=1e-9)


def test_unreachable_target_is_reported_with_closest_feasible_pose(flat_world):
    m = flat_world.model
    d = _stand(flat_world)
    p_t = np.array([1.5, -0.3, 0.9])  # 1.5 m ahead: out of reach while both feet stay put
    res = PreGraspIK(m, "right", IkConfig(max_iters=300)).solve(d.qpos.copy(), p_t, np.eye(3))
    assert not res.reachable
    assert res.reason in ("stalled", "max_iters", "com_outside_support")
    assert res.pos_error_m > 0.5
    p, _, _ = _palm(m, res.qpos, "right")
    np.testing.assert_allclose(p, res.hand_pos_world, atol=1e-9)
    # the closest feasible pose is within joint limits and closer than where it started
    for js in C.JOINTS:
        a = m.joint(js.name).qposadr[0]
        assert js.q_min_rad - 1e-6 <= res.qpos[a] <= js.q_max_rad + 1e-6
    p0, _, _ = _palm(m, d.qpos, "right")
    assert np.linalg.norm(p - p_t) < np.linalg.norm(p0 - p_t) - 0.1
    # the final pose's torso tilt and CoM margin as MuJoCo's own kinematics give them: leaning for it, inside support
    _, _, dk = _palm(m, res.qpos, "right")
    torso = m.body("torso_link").id
    assert res.torso_tilt_rad == pytest.approx(np.arccos(dk.xmat[torso].reshape(3, 3)[2, 2]), abs=1e-9)
    assert res.torso_tilt_rad > 0.3
    assert res.com_margin_m >= IkConfig().support_margin_m - 1e-9


def test_a_reach_plan_that_folds_the_torso_over_is_not_executed():
    """reach.max_torso_tilt_rad: a solved plan tilting the torso past it is not started and the phase ends
    target_unreachable; under it, it starts."""
    from types import SimpleNamespace

    from g1_stack.scenario import load_scenario
    from g1_stack.tasks.pregrasp import StandingReach

    scn = load_scenario("scenarios/pregrasp_table.yaml")
    for tilt, started in ((0.7, False), (0.5, True)):
        phase = StandingReach(scn)
        calls = []
        phase.ctrl = SimpleNamespace(start_path=lambda plan, t: calls.append(t), settled=lambda *a: False)
        phase.t0, phase.target = 0.0, SimpleNamespace(hand="right")
        phase._execute((SimpleNamespace(torso_tilt_rad=tilt), None, None), 1.0)
        assert bool(calls) is started
        assert (phase.after_tick(None, 1.0) == "target_unreachable") is not started


def test_pregrasp_path_keeps_clear_of_table_and_objects(plan_world, table_scene):
    from g1_stack.sim.truth import scene_pregrasp_target

    m = plan_world.model
    d = _stand(plan_world)
    tgt = scene_pregrasp_target(table_scene)
    obst = [int(g) for k in ("table", "object") for g in plan_world.scene_geoms[k]]
    cfg = IkConfig()
    res = PreGraspIK(m, tgt.hand, cfg, obst).solve(d.qpos.copy(), tgt.p_world, tgt.R_world)
    assert res.reachable, res.reason
    arm = [int(g) for g in plan_world.arm_geoms[tgt.hand]]
    ft = np.zeros(6)
    dd = mujoco.MjData(m)
    worst = np.inf
    for q in res.path:
        dd.qpos[:] = q
        mujoco.mj_forward(m, dd)
        worst = min(worst, min(mujoco.mj_geomDistance(m, dd, a, b, 0.3, ft) for a in arm for b in obst))
    assert worst > 0.0, f"IK path penetrates an obstacle by {-worst:.4f} m"
    assert worst >= cfg.final_clearance_m - 0.01


def test_bad_hand_name_is_rejected(flat_world):
    with pytest.raises(ValueError, match="hand must be 'left' or 'right'"):
        PreGraspIK(flat_world.model, "middle")
