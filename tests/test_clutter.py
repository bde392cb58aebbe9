"""Pre-grasp among distractors: the cluttered table generator, the reference image naming the target through the
planner's attention, the scenario's settings."""

from __future__ import annotations

import numpy as np
import pytest

from g1_stack.sim.scene import TableParams, generate_scene


def test_clutter_settings_leave_the_default_scenes_unchanged_and_do_what_they_say():
    """New table parameters draw nothing at their defaults (every existing seed builds the same scene); with them,
    distractors stand in the target's reach band, take its colour and stand closer."""
    plain = [generate_scene("table", TableParams(), s) for s in range(5)]
    again = [generate_scene("table", TableParams(distractor_in_reach=0.0, distractor_same_colour=0.0), s)
             for s in range(5)]
    for a, b in zip(plain, again):
        assert [(i.name, i.pos, i.color) for i in a.items] == [(i.name, i.pos, i.color) for i in b.items]
    P = TableParams(n_distractors=(3, 3), distractor_in_reach=1.0, distractor_same_colour=1.0, object_gap_m=0.04)
    for s in range(5):
        sc = generate_scene("table", P, s)
        table, objs = sc.item("table0"), sc.of_kind("object")
        front = table.pos[0] - table.geoms[0].size[0]
        assert len({o.color for o in objs}) == 1, "every distractor in the target's colour"
        for o in objs:
            assert P.object_depth_m[0] - 1e-9 <= o.pos[0] - front <= P.object_depth_m[1] + 1e-9
            assert P.object_lateral_m[0] - 1e-9 <= abs(o.pos[1]) <= P.object_lateral_m[1] + 1e-9


def test_reference_needs_the_planner():
    from g1_stack.scenario import load_scenario
    from models.config import ConfigError

    with pytest.raises(ConfigError, match="pregrasp.by"):
        load_scenario("scenarios/pregrasp_clutter.yaml", ["pregrasp.target=heuristic"])
    with pytest.raises(ConfigError, match="reference_png"):
        load_scenario("scenarios/pregrasp_vision.yaml", ["pregrasp.reference_png=x.png"])


@pytest.mark.parametrize("seed", [1, 6])
def test_the_reference_image_picks_the_named_one_of_two_objects(seed):
    """Two objects of different colours, both within reach (a fixed scene per seed): shown either one's reference
    picture, the planner's plan conditioned on the matched attention, refined by the depth stream, puts the palm at
    that object's pre-grasp pose (within 2 cm), and not at the other's."""
    from g1_stack.perception.tabletop import refine_with_depth
    from g1_stack.perception.targets import vision_pregrasp_target
    from g1_stack.scenario import DepthCameraConfig
    from g1_stack.sim.truth import object_reached
    from g1_stack.sim.views import SceneRenderer, reference_crop
    from models.g1.pregrasp import pose_from_surface_point
    from planner.policy import DiffusionPlanner

    scene = generate_scene("table", TableParams(n_distractors=(1, 1), distractor_in_reach=1.0, object_gap_m=0.06),
                           seed)
    objs = scene.of_kind("object")
    assert len(objs) == 2 and objs[0].color != objs[1].color
    views = {}
    for size in (64, 128):
        r = SceneRenderer(scene, size)
        T = r.set_view(0.0, 0.0, 0.0)
        views[size] = (r.render(), r.cam.intrinsics.K)
        r.close()
    (rgb, _, _), K64 = views[64]
    (_, depth, _), K128 = views[128]
    planner = DiffusionPlanner(threads=1)
    for o in objs:
        r = SceneRenderer(scene, 256)
        ref = reference_crop(r, o, np.random.default_rng([seed, 81]), size=64, distance_m=(0.7, 1.1), min_pixels=60)
        r.close()
        attention = planner.attention_from_reference(rgb, ref)
        _, info = vision_pregrasp_target(planner, rgb, T, K64, 0.0, 0.08, seed, 1, attention)
        p, top = refine_with_depth(np.array(info.surface_point_world), depth, T, K128, 0.0, DepthCameraConfig(),
                                   0.075, np.random.default_rng(0))
        assert top is not None and top.has_object
        tgt = pose_from_surface_point(p, T[:3, 3], 0.0, 0.08)
        name, err = object_reached(scene, tgt.p_world, tgt.hand)
        assert name == o.name and err < 0.02, (o.name, name, err)
