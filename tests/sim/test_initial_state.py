import mujoco
import numpy as np
import pytest

from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.initial_state import FLOOR_HEIGHT, grasp_yaw, hand_touches
from de_distill.sim.task import StackTask, is_stacked
from tests.sim.helpers import park_hand, stacked_cubes


def test_grasp_yaw_closes_across_the_narrowest_section():
    """A 2 x 6 cm bar closes across its 2 cm side; a square closes across either side."""
    rng = np.random.default_rng(0)
    bar = np.array([[x, y, z] for x in (-0.01, 0.01) for y in (-0.03, 0.03) for z in (0, 0.02)])
    assert abs(grasp_yaw(bar, rng)) < np.radians(1)  # closing along x
    turn = np.radians(30)
    rot = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    assert abs(grasp_yaw(bar @ rot.T, rng) - turn) < np.radians(1)
    square = bar * [3, 1, 1]
    assert {round(np.degrees(grasp_yaw(square, rng))) % 180 for _ in range(20)} == {0, 90}


def test_hand_touches_counts_penetration_only():
    """The open hand around the top cube of a stack touches nothing; through it, it does."""
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    env.reset(seed=0)
    stacked_cubes(env)
    top = env.scene.object_pos("red")
    for offset, touches in (([0, 0, 0], False), ([0.04, 0, 0], True)):
        park_hand(env, top + offset, yaw=0.0)  # the fingers beside the cube / one through it
        mujoco.mj_forward(env.scene.model, env.scene.data)
        assert hand_touches(env.scene) is touches
    env.close()


@pytest.mark.parametrize("object_set", ["set1", "set2", "set3", "set4", "set5"])
def test_released_start_leaves_the_hand_clear_of_every_shape(object_set):
    """Drawn beside the top of any shape, the hand is raised until it touches nothing."""
    env = RGBStackingEnv(object_set=object_set, render_images=False)
    for seed in range(3):
        env.reset(seed=seed, options={"task": "green-on-red", "stacked": ["red-on-blue"],
                                      "released": True})
        assert not hand_touches(env.scene)
        assert env.scene.tcp_pos()[2] > env.scene.object_vertices("red")[:, 2].max() - 0.021
    env.close()


@pytest.mark.parametrize("object_set", ["cubes", "set1", "set2"])
def test_toppled_start_lays_the_top_over_beside_its_bottom(object_set):
    """``toppled``: the stack is built, then its top lies tipped over beside its bottom, at
    rest inside the basket, the same way for the same seed."""
    env = RGBStackingEnv(object_set=object_set, render_images=False)
    options = {"task": "red-on-blue", "stacked": ["red-on-blue"], "released": True}
    for seed in range(3):
        env.reset(seed=seed, options=options)
        up = env.scene.data.xmat[env.scene.object_body["red"]].reshape(3, 3).T.copy()
        env.reset(seed=seed, options=options | {"toppled": True})
        scene = env.scene
        assert not is_stacked(scene, StackTask("red", "blue"), ignore_robot=True)
        red, blue = scene.object_pos("red"), scene.object_pos("blue")
        assert np.linalg.norm(red[:2] - blue[:2]) < 0.15 and scene.object_speed("red") < 0.05
        assert scene.object_vertices("red")[:, 2].min() > FLOOR_HEIGHT - 0.002
        turned = scene.data.xmat[scene.object_body["red"]].reshape(3, 3).T @ up.T
        assert np.degrees(np.arccos(np.clip((np.trace(turned) - 1) / 2, -1, 1))) > 30
        state = scene.get_state()
        env.reset(seed=seed, options=options | {"toppled": True})
        np.testing.assert_array_equal(env.scene.get_state(), state)
    env.close()
