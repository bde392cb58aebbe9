"""Scene families: appearance randomisation and the held-out family. Every family builds and renders the same
images from the same seed; the held-out family shares no set or range with the training one; an appearance changes
the look, not the geometry; camera effects against closed forms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from g1_stack.sim.appearance import NOVEL, TRAIN, CameraEffects, apply_camera_effects, families_disjoint
from g1_stack.sim.scene import RoomParams, TableParams, generate_scene
from g1_stack.sim.textures import IMAGE_TEXTURES, texture_image
from g1_stack.sim.views import SceneRenderer
from planner.simdata.labels import scene_for


def _render(scene, yaw=0.0):
    r = SceneRenderer(scene)
    try:
        r.set_view(*scene.robot_start_xy_yaw[:2], yaw, np.random.default_rng(3))
        return r.render()[0]
    finally:
        r.close()


@pytest.mark.parametrize("family", ["plain", "train", "novel"])
@pytest.mark.parametrize("task", ["explore", "pregrasp"])
def test_every_family_renders_the_same_images_from_the_same_seed(family, task):
    a, b, c = _render(scene_for(task, 11, family)), _render(scene_for(task, 11, family)), _render(scene_for(task, 12, family))
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b), "the same seed: the same scene, look and camera effects"
    assert not np.array_equal(a, c), "another seed: another image"


def test_the_novel_family_shares_no_range_with_training():
    assert families_disjoint(TRAIN, NOVEL) == []
    # the check itself: an overlap of one range, or one texture kind in common, is reported
    assert families_disjoint(TRAIN, dataclasses.replace(NOVEL, exposure=(1.2, 1.5))) == ["exposure"]
    assert families_disjoint(TRAIN, dataclasses.replace(NOVEL, floor_textures=("carpet", "wood"))) == ["floor_textures"]
    # scene generators and shapes: training scenes are rooms and tables of primitives and blocks, never the held-out
    # corridors, L-rooms, chairs, shelves, mugs or bottles
    held_out_geoms = {"handle", "neck", "seat", "back", "board0"}
    for seed in range(12):
        for task in ("explore", "pregrasp"):
            tr, nv = scene_for(task, seed, "train"), scene_for(task, seed, "novel")
            assert tr.kind in ("room", "table") and nv.kind in ("corridor", "lroom", "table")
            assert not {g.name for it in tr.items for g in it.geoms} & held_out_geoms
            if task == "pregrasp":
                assert {g.name for g in nv.item(nv.target).geoms} & {"handle", "neck"}
    assert {scene_for("explore", s, "novel").kind for s in range(4)} == {"corridor", "lroom"}


def test_every_familys_rooms_have_footprints_the_occupancy_reads():
    """Clutter of every primitive, chairs, shelves and rotated walls: the occupancy grid holds each item's footprint
    centre, and the start is free."""
    from planner.geometry import Occupancy

    for family in ("plain", "train", "novel"):
        for seed in range(8):
            scene = scene_for("explore", seed, family)
            occ = Occupancy(scene)
            centres = np.array([it.pos[:2] for it in scene.items if it.kind in ("obstacle", "table")])
            assert np.all(occ.clearance(centres) == 0.0)
            assert occ.clearance(np.zeros((1, 2)))[0] > 0.3


def test_an_appearance_changes_the_look_not_the_geometry():
    for kind, params in (("room", RoomParams()), ("table", TableParams())):
        plain, train = generate_scene(kind, params, 7), generate_scene(kind, params, 7, "train")
        assert plain.appearance is None and train.appearance is not None
        assert [(it.name, it.pos, it.yaw_rad) for it in plain.items] == [(it.name, it.pos, it.yaw_rad) for it in train.items]
        assert not np.array_equal(_render(plain), _render(train))


def test_camera_effects_against_closed_forms():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    assert np.array_equal(apply_camera_effects(img, CameraEffects(), rng), img), "no effect: the image unchanged"
    out = apply_camera_effects(img, CameraEffects(exposure=1.5, white_balance=(1.0, 0.5, 1.0)), rng)
    want = np.clip(np.round(img.astype(np.float32) * np.array([1.5, 0.75, 1.5], np.float32)), 0, 255)
    assert np.array_equal(out, want.astype(np.uint8))
    noisy = apply_camera_effects(np.full((64, 64, 3), 128, np.uint8), CameraEffects(noise_sigma=5.0), rng)
    assert abs(float(noisy.std()) - 5.0) < 0.3 and abs(float(noisy.mean()) - 128) < 0.3
    flat = np.full((64, 64, 3), 90, np.uint8)
    assert np.abs(apply_camera_effects(flat, CameraEffects(jpeg_quality=40, blur_sigma_px=1.0), rng).astype(int)
                  - 90).max() <= 2, "blur and JPEG keep a flat image flat"


@pytest.mark.parametrize("kind", IMAGE_TEXTURES)
def test_image_textures_are_seeded_and_use_both_colours(kind):
    a = texture_image(kind, np.random.default_rng(1), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert a.shape == (128, 128, 3) and a.dtype == np.uint8
    assert np.array_equal(a, texture_image(kind, np.random.default_rng(1), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    # between the two colours (tiles shade each tile by up to 12 %)
    assert a[..., 0].max() > 200 and a[..., 2].max() > 200 and a[..., 1].max() <= 0.12 * 255


def test_training_data_are_never_drawn_from_the_held_out_family(tmp_path):
    from planner.simdata.generate import generate

    with pytest.raises(ValueError, match="novel is held out"):
        generate(tmp_path, {"explore": range(0, 1)}, {"explore": 1}, family="novel")


def test_a_data_folder_holds_one_family(tmp_path):
    """A new folder takes any training family; one that holds plain scenes refuses train ones (and the reverse)."""
    import json

    from planner.simdata.generate import generate

    for d in ("t", "p"):  # the one shard already there: nothing is rendered, the bookkeeping alone runs
        (tmp_path / d).mkdir()
        np.savez(tmp_path / d / "explore_0000.npz", task=np.zeros(0))
    generate(tmp_path / "t", {"explore": range(0, 1)}, {"explore": 1}, family="train", workers=1)
    assert json.loads((tmp_path / "t" / "manifest.json").read_text())["family"] == "train"
    generate(tmp_path / "p", {"explore": range(0, 1)}, {"explore": 1}, workers=1)
    with pytest.raises(ValueError, match="holds plain scenes"):
        generate(tmp_path / "p", {"explore": range(0, 1)}, {"explore": 1}, family="train", workers=1)


def test_plain_scenes_stay_the_same_seed_for_seed():
    """Pinned from the generator before the families existed: a plain room's and table's floor colour (drawn after
    everything else in the scene, so any new draw before it shows here)."""
    assert generate_scene("room", RoomParams(), 3).floor_rgba == pytest.approx(
        (0.4144130527183108, 0.43269294350434584, 0.4710229002404803, 1.0), abs=1e-12)
    assert generate_scene("table", TableParams(), 3).floor_rgba == pytest.approx(
        (0.42405399916753883, 0.40332607406878757, 0.3742477100236875, 1.0), abs=1e-12)
