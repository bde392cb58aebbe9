"""Walk, then reach: the stance geometry and the pose approach (closed forms), and a short
closed-loop episode through all three phases (navigation -> pre-grasp mode -> reach)."""

from __future__ import annotations

import numpy as np
import pytest

from control.locomotion.commands import PoseApproach, PoseApproachConfig
from g1_stack.runner import run_one
from g1_stack.perception.scene_model import (OBJECT_RADIUS_M, TABLE_EDGE_BEHIND_POINT_M, TABLE_TOP_BELOW_POINT_M,
                                             perceived_scene)
from g1_stack.tasks.phases.approach import stance_for


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
def test_stance_puts_the_object_ahead_and_aside_in_the_heading_frame(heading):
    fwd = np.array([np.cos(heading), np.sin(heading)])
    left = np.array([-fwd[1], fwd[0]])
    robot = np.array([0.3, -0.2])
    for aside, expect in ((0.5, 0.17), (0.12, 0.12), (0.02, 0.10), (-0.3, -0.17), (-0.11, -0.11)):
        obj = robot + 0.9 * fwd + aside * left
        st = stance_for(obj, robot, heading, 0.32, (0.10, 0.17))
        rel = obj - st
        assert rel @ fwd == pytest.approx(0.32, abs=1e-9)
        assert rel @ left == pytest.approx(expect, abs=1e-9), "the side kept, the offset clamped into the range"


def test_pose_approach_commands_toward_the_pose_saturates_and_stops():
    cfg = PoseApproachConfig(max_speed_m_s=0.15, max_vy_m_s=0.12, k_pos=1.0, k_yaw=1.0)
    pa = PoseApproach([1.1, 0.05], 0.2, cfg)
    v = pa.command(1.0, 0.0, 0.0)  # 0.1 m ahead, 0.05 m left, 0.2 rad to turn left
    assert v == pytest.approx([0.1, 0.05, 0.2])
    far = PoseApproach([3.0, 4.0], 0.0, cfg).command(0.0, 0.0, 0.0)
    assert np.hypot(far[0], far[1]) <= 0.15 + 1e-12 and abs(far[1]) <= 0.12 + 1e-12
    # in the heading frame: a goal to the robot's left when it faces +y is at world -x
    side = PoseApproach([-0.1, 0.0], np.pi / 2, cfg).command(0.0, 0.0, np.pi / 2)
    assert side == pytest.approx([0.0, 0.1, 0.0], abs=1e-12)
    done = PoseApproach([0.01, 0.0], 0.0, cfg)
    assert np.all(done.command(0.0, 0.0, 0.01) == 0.0) and done.done


def test_pose_approach_turns_in_place_first_when_the_heading_is_far_off():
    cfg = PoseApproachConfig(turn_first_rad=0.12)
    pa = PoseApproach([1.0, 0.3], 0.5, cfg)
    v = pa.command(0.0, 0.0, 0.0)
    assert v[0] == 0.0 and v[1] == 0.0 and v[2] > 0, "0.5 rad off: turn only"
    v = pa.command(0.0, 0.0, 0.45)
    assert v[0] > 0 and v[2] > 0, "within 0.12 rad: translate and turn together"
    assert PoseApproach([1.0, 0.3], 0.5).command(0.0, 0.0, 0.0)[0] > 0, "off by default"


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_perceived_table_and_object_sit_where_the_approach_point_says(side):
    heading = 0.4
    fwd, left = np.array([np.cos(heading), np.sin(heading)]), np.array([-np.sin(heading), np.cos(heading)])
    viewer = np.array([1.0, 2.0])
    p = np.array([*(viewer + 0.35 * fwd + side * 0.12 * left), 0.78])
    sc = perceived_scene(p, viewer, heading)
    table, obj = sc.item("table0"), sc.item("obj0")
    assert table.top_z_m == pytest.approx(0.78 - TABLE_TOP_BELOW_POINT_M)
    top = table.geoms[0]
    edge = np.array(table.pos[:2]) - top.size[0] * fwd  # the near edge's midpoint
    assert (p[:2] - edge) @ fwd == pytest.approx(TABLE_EDGE_BEHIND_POINT_M)
    off = np.array(obj.pos[:2]) - p[:2]
    assert np.linalg.norm(off) == pytest.approx(OBJECT_RADIUS_M)
    # the hand on the object's side reaches it from outside: the object lies beyond the approach point,
    # toward the robot's mid-line
    assert off @ left * side < 0
    assert obj.pos[2] - obj.half_height_m() == pytest.approx(table.top_z_m), "standing on the top"


def test_perceived_scene_from_a_depth_measurement_uses_the_measured_geometry():
    from g1_stack.perception.tabletop import TableTop

    heading = -0.3
    fwd, left = np.array([np.cos(heading), np.sin(heading)]), np.array([-np.sin(heading), np.cos(heading)])
    c = np.array([*(0.4 * fwd - 0.15 * left), 0.70])
    m = TableTop(0.66, 0.28, c, 0.032, 500, 80)
    sc = perceived_scene(m.surface_point(-1.0, heading, 0.075), np.zeros(2), heading, m)
    table, obj = sc.item("table0"), sc.item("obj0")
    assert table.top_z_m == pytest.approx(0.66)
    edge = np.array(table.pos[:2]) - table.geoms[0].size[0] * fwd
    assert edge @ fwd == pytest.approx(0.28)
    assert np.allclose(obj.pos[:2], c[:2]) and obj.geoms[0].size[0] == pytest.approx(0.032)
    assert obj.pos[2] - obj.half_height_m() == pytest.approx(0.66), "standing on the measured top"


@pytest.mark.slow
def test_walk_then_reach_switches_modes_and_controllers_in_order():
    # the table 2.0-2.1 m ahead: goal-mode navigation, the pre-grasp-mode looks and stance, the
    # hand-over to the reach controller, the reach settling. How well the reach ends is measured
    # by `g1-stack validate` (README: "Planner in the loop"), not asserted here.
    m = run_one("scenarios/walk_then_reach.yaml", 4, None,
                ["scene.params.table_distance_m=[2.0,2.1]", "scene.params.robot_lateral_m=[0.0,0.0]"])
    assert not m["fell"]
    ph = m["phases"]
    assert 0.0 == ph["navigate"] < ph["approach"] < ph["reach"], "navigate -> pre-grasp mode -> reach controller"
    assert m["plans"] >= 10 and m["approach_looks"] >= 5, "goal-mode plans, then pre-grasp-mode looks"
    assert m["distance_m"] > 1.0, "it walked to the table"
    assert m["status"] == "reached" and m["settle_time_s"] > ph["reach"], "the reach ran and settled"


def _looks(ap, n, p, xy, top):
    for i in range(n):
        ap.add_look(float(i), p, xy, np.array([*xy, 1.2]), top)


def test_stance_approach_searches_when_the_looks_see_the_table_but_no_object():
    from g1_stack.scenario import ApproachConfig
    from g1_stack.perception.tabletop import TableTop
    from g1_stack.tasks.phases import StanceApproach

    cfg = ApproachConfig(search_turn_rad=0.6, max_searches=3)
    xy = np.array([1.0, 0.0])
    ap = StanceApproach(cfg, xy, 0.0)
    ap.sub = "look"
    empty = TableTop(0.65, 1.4, None, 0.0, 400, 0, top_centroid_xy=np.array([1.6, -0.4]))  # more table on the right
    _looks(ap, cfg.filter_n, np.array([1.5, 0.1, 0.72]), xy, empty)
    assert ap.searches == 1 and ap.sub == "lower" and ap.stance is None
    assert ap.heading == pytest.approx(-0.6), "turns toward where more of the table shows"
    ap.sub = "look"
    _looks(ap, cfg.filter_n, np.array([1.5, 0.1, 0.72]), xy, empty)
    assert ap.searches == 2 and ap.heading == pytest.approx(-1.2), "further that way"
    ap.sub = "look"
    _looks(ap, cfg.filter_n, np.array([1.5, 0.1, 0.72]), xy, empty)
    assert ap.searches == 3 and ap.heading == pytest.approx(0.6), "then the other side"
    ap.sub = "look"
    _looks(ap, cfg.filter_n, np.array([1.5, 0.1, 0.72]), xy, empty)
    assert ap.searches == 3 and ap.failed and ap.stance is None and not ap.ready, \
        "searches used up: the object is not found; no stance from points the depth does not confirm"
    no_depth = StanceApproach(cfg, xy, 0.0)
    no_depth.sub = "look"
    _looks(no_depth, cfg.filter_n, np.array([1.5, 0.1, 0.72]), xy, None)
    assert no_depth.stance is not None and no_depth.searches == 0, "without depth: the planner's points"


def test_stance_approach_faces_the_measured_table_edge_and_uses_the_measured_object():
    from g1_stack.scenario import ApproachConfig
    from g1_stack.perception.tabletop import TableTop
    from g1_stack.tasks.phases import StanceApproach

    cfg = ApproachConfig()
    xy = np.array([0.0, 0.0])
    ap = StanceApproach(cfg, xy, 0.0)
    ap.sub = "look"
    obj = np.array([0.8, -0.2, 0.70])
    seen = TableTop(0.65, 0.72, obj, 0.03, 400, 60, np.array([0.9, 0.0]), normal_yaw_rad=0.2)
    p_seen = seen.surface_point(-1.0, 0.0, 0.075)
    for i in range(cfg.filter_n):  # one look misses the object: its planner point is not used
        ap.add_look(float(i), p_seen if i else np.array([0.9, 0.3, 0.6]), xy, np.array([0.0, 0.0, 1.2]),
                    seen if i else TableTop(0.65, 0.72, None, 0.0, 400, 0, np.array([0.9, 0.0])))
    assert np.allclose(ap.p_obj, p_seen)
    assert ap.heading == pytest.approx(0.2) and ap.sub == "lower"
    assert np.allclose(ap.stance, stance_for(p_seen, xy, 0.2, cfg.object_forward_m, cfg.object_lateral_m))


def test_stance_approach_steps_back_when_nearer_the_edge_than_the_stance_allows():
    from g1_stack.scenario import ApproachConfig
    from g1_stack.perception.tabletop import TableTop
    from g1_stack.tasks.phases import StanceApproach

    cfg = ApproachConfig(max_corrections=0, min_edge_m=0.22, square_to_table=False)
    xy = np.array([0.0, 0.0])
    ap = StanceApproach(cfg, xy, 0.0)
    ap.stance = xy.copy()  # as if a step had already gone there
    ap.sub = "look"
    obj = np.array([0.30, -0.13, 0.70])
    top = TableTop(0.65, 0.16, obj, 0.03, 400, 60, np.array([0.5, 0.0]))  # the edge 0.16 m ahead
    _looks(ap, cfg.filter_n, top.surface_point(-1.0, 0.0, 0.075), xy, top)
    assert ap.backoffs == 1 and ap.sub == "lower", "one step back, although no corrections are left"
    assert ap.stance[0] == pytest.approx(0.16 - 0.22), "to min_edge_m from the measured edge"
    ap.sub = "look"
    _looks(ap, cfg.filter_n, top.surface_point(-1.0, 0.0, 0.075), xy, top)
    assert ap.ready and ap.backoffs == 1, "at most one"


def test_stance_approach_stops_a_step_that_carries_the_robot_away():
    """Stepping to a stance 0.3 m ahead: while the odometry comes closer nothing changes; once it
    is more than ``diverge_m`` further than the closest it came, the move stops (zero command,
    counted) and the approach goes on to settle and look again."""
    from g1_stack.scenario import ApproachConfig
    from g1_stack.tasks.phases import StanceApproach

    cfg = ApproachConfig()
    ap = StanceApproach(cfg, np.zeros(2), 0.0)
    ap.move, ap.sub = PoseApproach(np.array([0.3, 0.0]), 0.0, cfg.move), "move"
    for x in (0.0, 0.05, 0.10):
        assert ap.command(0.0, x, 0.0, 0.0, False, False)[0] > 0 and ap.diverged == 0
    assert ap.command(0.1, 0.10 - cfg.diverge_m + 0.01, 0.0, 0.0, False, False)[0] > 0, "within diverge_m: walks on"
    v = ap.command(0.2, 0.10 - cfg.diverge_m - 0.01, 0.0, 0.0, False, False)
    assert ap.diverged == 1 and ap.move.done and np.allclose(v, 0.0), "carried away: stop"
    ap.command(0.3, -0.1, 0.0, 0.0, True, False)
    ap.command(0.3 + cfg.settle_s, -0.1, 0.0, 0.0, True, False)
    assert ap.sub == "rise", "standing: settle, then rise to look again"


def test_walk_then_reach_does_not_reach_from_off_the_stance():
    # with no tolerance the robot is always off its stance by a few mm: the task must end
    # standing with status stance_not_reached, before any reach
    m = run_one("scenarios/walk_then_reach.yaml", 4, None,
                ["scene.params.table_distance_m=[2.0,2.1]", "scene.params.robot_lateral_m=[0.0,0.0]",
                 "approach.max_stance_error_m=0.0"])
    assert m["status"] == "stance_not_reached" and not m["success"]
    assert "reach" not in m["phases"] and not m["fell"] and m["collisions"] == 0
