import numpy as np
import pytest

from de_distill.dispatcher.segmentation import HUE_RANGES, ColorSegmenter
from de_distill.sim import RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES, SceneLayout
from de_distill.sim.backgrounds import (
    BACKGROUNDS,
    HELDOUT_BACKGROUNDS,
    PLAIN,
    TRAIN_BACKGROUNDS,
    draw_background,
)
from de_distill.sim.scene import Scene


def test_two_disjoint_families_of_varied_looks():
    train, heldout = {b.name for b in TRAIN_BACKGROUNDS}, {b.name for b in HELDOUT_BACKGROUNDS}
    assert not train & heldout and len(train) >= 4 and len(heldout) >= 4
    assert len(train | heldout) >= 8 and PLAIN.name not in train | heldout
    # walls of a task colour in each family: what a colour dispatcher must not take for objects
    walls = {b.name: np.full((4, 4, 3), np.array(b.walls) * 255, np.uint8)
             for b in BACKGROUNDS.values()}
    task_hued = ColorSegmenter().segment(walls, ["red", "green", "blue"])
    hued = {name for name, masks in task_hued.items() if masks.any()}
    assert hued & train and hued & heldout
    assert set(HUE_RANGES) >= {"red", "green", "blue"}


def test_the_episode_seed_picks_the_look_and_keeps_the_layout():
    draws = {family: {draw_background(family, np.random.default_rng(s)).name for s in range(40)}
             for family in ("train", "heldout")}
    assert draws["train"] == {b.name for b in TRAIN_BACKGROUNDS}
    assert draws["heldout"] == {b.name for b in HELDOUT_BACKGROUNDS}
    with pytest.raises(ValueError, match="choose from train, heldout"):
        draw_background("test", np.random.default_rng(0))
    plain, held = RGBStackingEnv(), RGBStackingEnv(condition="background")
    looks = []
    for seed in range(4):
        a, _ = plain.reset(seed=seed)
        b, _ = held.reset(seed=seed)
        np.testing.assert_array_equal(a["physics"], b["physics"])  # same objects, same places
        assert np.abs(a["front_left"].astype(int) - b["front_left"]).mean() > 5
        looks.append(held.scene.layout.background.name)
    assert set(looks) <= {b.name for b in HELDOUT_BACKGROUNDS} and len(set(looks)) >= 2
    held.reset(seed=1)
    assert held.scene.layout.background.name == looks[1]
    assert plain.scene.layout.background == PLAIN


def test_the_empty_workspace_differs_only_where_the_foreground_is():
    env = RGBStackingEnv(condition="background:train")
    env.reset(seed=3)
    scene = Scene(SceneLayout(env.scene.layout.objects, TRAIN_BACKGROUNDS[0]), 64)
    scene.set_state(env.scene.get_state())
    full, empty, front = scene.render(), scene.render_empty(), scene.foreground()
    for cam in CAMERA_NAMES:
        changed = np.abs(full[cam].astype(int) - empty[cam]).max(axis=2) > 0
        assert not changed[front[cam] == 0].any()  # nothing moved behind the foreground
        assert changed[front[cam] > 0].mean() > 0.9
    assert any((front[cam] == 255).any() for cam in CAMERA_NAMES)  # the gripper is foreground
    scene.close()
