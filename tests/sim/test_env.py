import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from de_distill.sim import ENV_ID, RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import STATE_NAMES
from de_distill.sim.objects import RGBA, TEST_TRIPLETS
from de_distill.sim.task import StackTask, is_stacked
from tests.sim.helpers import park_hand, place, settle, stacked_cubes


@pytest.fixture(scope="module")
def env():
    e = RGBStackingEnv(object_set="cubes")
    yield e
    e.close()


def test_gymnasium_contract():
    env = gym.make(ENV_ID, object_set="set1").unwrapped
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert set(obs) == {"state", "physics", *CAMERA_NAMES}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert 0.0 <= reward <= 1.0 and not terminated and not truncated
    assert {"success", "stacked", "stages", "task", "objects"} <= set(info)


def test_importing_the_package_registers_the_environment():
    """``import de_distill`` alone makes the id known, without loading the simulator; the
    simulator loads on ``gym.make``, as with gym_aloha."""
    code = ("import sys, gymnasium as gym, de_distill; "
            "assert de_distill.ENV_ID in gym.registry and 'mujoco' not in sys.modules; "
            "env = gym.make(de_distill.ENV_ID, render_images=False); "
            "print(type(env.unwrapped).__name__, env.reset(seed=0)[0]['state'].shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.split() == ["RGBStackingEnv", f"({len(STATE_NAMES)},)"]


def test_episode_truncates_at_400_steps():
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    env.reset(seed=0)
    for step in range(1, 401):
        *_, terminated, truncated, _ = env.step(np.zeros(5))
        assert not terminated
        assert truncated == (step == 400)


def test_same_seed_same_states_and_images():
    runs = []
    for _ in range(2):
        env = RGBStackingEnv(object_set="set3")
        obs, _ = env.reset(seed=11)
        actions = np.random.default_rng(5).uniform(-1, 1, (30, 5))
        for a in actions:
            obs, *_ = env.step(a)
        runs.append(obs)
        env.close()
    for key in runs[0]:
        np.testing.assert_array_equal(runs[0][key], runs[1][key])
    other = RGBStackingEnv(object_set="set3")
    obs_other, _ = other.reset(seed=12)
    assert not np.array_equal(obs_other["physics"], RGBStackingEnv(object_set="set3").reset(
        seed=11)[0]["physics"])


@pytest.mark.parametrize("name", list(TEST_TRIPLETS))
def test_test_sets_load_their_objects(name):
    env = RGBStackingEnv(object_set=name, render_images=False)
    _, info = env.reset(seed=0)
    assert tuple(info["objects"][c] for c in ("red", "green", "blue")) == TEST_TRIPLETS[name]
    # Objects rest inside the basket, above its floor.
    for colour in ("red", "green", "blue"):
        v = env.scene.object_vertices(colour)
        assert v[:, 2].min() > 0.045
        assert np.all(np.abs(env.scene.object_pos(colour)[:2] - [0.6, 0.0]) < 0.25)


@pytest.mark.parametrize("name", ["train", "heldout"])
def test_random_sets_draw_per_episode(name):
    env = RGBStackingEnv(object_set=name, render_images=False)
    draws = {tuple(env.reset(seed=s)[1]["objects"].values()) for s in range(4)}
    assert len(draws) > 1
    assert tuple(env.reset(seed=2)[1]["objects"].values()) == \
        tuple(RGBStackingEnv(object_set=name, render_images=False).reset(seed=2)[1][
            "objects"].values())


def test_cameras_are_non_empty_and_distinct(env):
    obs, _ = env.reset(seed=0)
    images = [obs[c] for c in CAMERA_NAMES]
    for img in images:
        assert img.shape == (64, 64, 3) and img.dtype == np.uint8
        assert img.std() > 10
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.abs(images[i].astype(int) - images[j]).mean() > 5


def test_image_size_128():
    obs, _ = RGBStackingEnv(object_set="cubes", image_size=128).reset(seed=0)
    assert obs["front_left"].shape == (128, 128, 3)


def test_segmentation_matches_object_colours(env):
    obs, _ = env.reset(seed=4)
    seg = env.scene.segmentation()
    for cam in CAMERA_NAMES:
        rgb = obs[cam].astype(float)
        for k, colour in enumerate(env.scene.object_names, start=1):
            mask = seg[cam] == k
            if mask.sum() < 5:
                continue
            mean = rgb[mask].mean(0)
            assert np.argmax(mean) == int(np.argmax(RGBA[colour][:3])), (cam, colour)
    visible = {k for cam in CAMERA_NAMES for k in np.unique(seg[cam])}
    assert visible >= {1, 2, 3}


def test_success_criterion_on_hand_placed_states(env):
    env.reset(seed=0, options={"task": "stack red on blue"})
    stacked_cubes(env, "red", "blue")
    from de_distill.sim.task import StackTask, is_stacked

    assert is_stacked(env.scene, StackTask("red", "blue"))
    assert not is_stacked(env.scene, StackTask("blue", "red"))
    assert not is_stacked(env.scene, StackTask("green", "blue"))
    # Side by side: not stacked.
    place(env, "red", (0.6, 0.06, 0.0748))
    settle(env)
    assert not is_stacked(env.scene, StackTask("red", "blue"))
    # Held in the air above blue (not touching): not stacked.
    place(env, "red", (0.6, 0.0, 0.2))
    env.scene.data.qvel[:] = 0
    import mujoco

    mujoco.mj_forward(env.scene.model, env.scene.data)
    assert not is_stacked(env.scene, StackTask("red", "blue"))


def test_stack_touching_the_gripper_is_not_success(env):
    env.reset(seed=0)
    stacked_cubes(env)
    from de_distill.sim.task import StackTask, is_stacked

    # Gripper closes on the top cube: the top touches the robot.
    park_hand(env, (0.6, 0.0, 0.1252))
    env.scene.data.ctrl[:] = 0.041
    settle(env, 0.3)
    assert env.scene.grasped_object() == "red"
    assert not is_stacked(env.scene, StackTask("red", "blue"))
    assert is_stacked(env.scene, StackTask("red", "blue"), ignore_robot=True)


def test_hand_load_is_the_contact_force_on_the_hand(env):
    """Zero in free air; a cube held still in the air weighs on the hand with m*g; the
    state's load components are that force."""
    obs, _ = env.reset(seed=0)
    scene = env.scene
    assert obs["state"].shape == (len(STATE_NAMES),) and STATE_NAMES[8:] == (
        "load_x", "load_y", "load_z")
    park_hand(env, (0.6, 0.1, 0.26))
    settle(env, 0.2)
    np.testing.assert_array_equal(scene.hand_load(), np.zeros(3))
    place(env, "red", (0.6, 0.0, 0.2))
    park_hand(env, (0.6, 0.0, 0.2))
    env.scene.data.ctrl[:] = 0.041
    settle(env, 0.5)
    assert scene.grasped_object() == "red"
    weight = scene.model.body_mass[scene.object_body["red"]] * scene.model.opt.gravity
    np.testing.assert_allclose(scene.hand_load(), weight, atol=0.02 * np.linalg.norm(weight))
    obs = env.step(np.array([0, 0, 0, 0, 1.0], np.float32))[0]
    np.testing.assert_allclose(obs["state"][8:], scene.hand_load(), rtol=1e-6, atol=1e-6)


def test_success_needs_ten_steps_of_holding(env):
    env.reset(seed=0)
    stacked_cubes(env)
    infos = [env.step(np.array([0, 0, 0, 0, -1.0]))[4] for _ in range(10)]
    assert all(i["stacked"] for i in infos)
    assert [i["success"] for i in infos] == [False] * 9 + [True]
    assert infos[-1]["reward"] >= 0.8


def test_shaped_reward_stages(env):
    _, info = env.reset(seed=1)
    assert info["reward"] < 0.2 and info["stages"]["stack"] == 0.0
    stacked_cubes(env)
    info = env.step(np.array([0, 0, 1.0, 0, -1.0]))[4]
    assert info["stages"]["stack"] == 1.0
    assert info["reward"] > 0.8


@pytest.mark.parametrize("condition,n_objects", [
    ("background", 3), ("recolor", 3), ("four-objects", 4), ("single-object", 2)])
def test_conditions(condition, n_objects):
    env = RGBStackingEnv(object_set="cubes", condition=condition)
    obs, info = env.reset(seed=0, options={"task": "green-on-red"})
    assert env.observation_space.contains(obs)
    assert len(env.scene.object_names) == n_objects
    if condition == "recolor":
        rgba = env.scene.model.geom_rgba[env.scene.object_geom["blue"]]
        np.testing.assert_allclose(rgba, RGBA["yellow"], atol=1e-6)
    if condition == "single-object":
        assert set(env.scene.object_names) == {"green", "red"}
    plain = RGBStackingEnv(object_set="cubes").reset(seed=0, options={"task": "green-on-red"})[0]
    if condition == "background":
        assert np.abs(obs["front_left"].astype(int) - plain["front_left"]).mean() > 5


def test_pair_is_a_reset_option(env):
    _, info = env.reset(seed=0, options={"task": "blue-on-green"})
    assert info["pair"] == "blue-on-green" and info["task"] == "stack blue on green"
    stacked_cubes(env, "blue", "green")
    assert env.step(np.array([0, 0, 1.0, 0, -1.0]))[4]["stacked"]


@pytest.mark.parametrize("kwargs,message", [
    ({"object_set": "set9"}, "choose from cubes"),
    ({"condition": "fog"}, "choose from none"),
    ({"cameras": ("top",)}, "unknown cameras"),
])
def test_bad_construction(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RGBStackingEnv(**kwargs)


@pytest.mark.parametrize("task,message", [
    ("stack purple on blue", "choose from red, green, blue"),
    ("stack red on red", "itself"),
    ("put the red thing somewhere", "malformed task"),
])
def test_bad_tasks(env, task, message):
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options={"task": task})


def test_bad_actions(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(5,\)"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, np.nan, 0, 0, 0]))


def test_workspace_and_gripper_leash(env):
    env.reset(seed=0)
    for _ in range(120):
        env.step(np.array([1.0, 1.0, -1.0, 1.0, 1.0]))
    tcp = env.scene.tcp_pos()
    from de_distill.sim.env import WORKSPACE_HIGH, WORKSPACE_LOW

    assert np.all(tcp >= WORKSPACE_LOW - 0.01) and np.all(tcp <= WORKSPACE_HIGH + 0.01)
    assert abs(env.scene.tcp_yaw()) <= np.pi / 2 + 0.05
    target, _ = env.scene.mocap_pose()
    assert np.all(np.abs(target - tcp) <= 0.02 + 1e-6)


def test_missing_meshes_error_names_the_install_command(monkeypatch):
    from de_distill.sim import objects

    objects.mesh_root.cache_clear()
    monkeypatch.setattr(objects, "_MESH_MODULE", "no_such_package.rgb_objects")
    try:
        with pytest.raises(objects.MissingMeshesError, match="pip install --no-deps"):
            objects.mesh_root()
    finally:
        monkeypatch.undo()
        objects.mesh_root.cache_clear()


def test_physics_state_round_trip(env):
    obs, _ = env.reset(seed=7)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.3, -0.2, -0.5, 0.1, 1.0]))
    state, images = obs["physics"].copy(), env.scene.render()
    env.reset(seed=8)
    env.scene.set_state(state)
    for cam, img in env.scene.render().items():
        np.testing.assert_array_equal(img, images[cam])
    with pytest.raises(ValueError, match="physics state has shape"):
        env.scene.set_state(state[:-1])


def test_one_pass_rendering_matches_mujoco_renderer():
    """Our viewport renderer gives the same RGB and segmentation as mujoco.Renderer."""
    import mujoco

    env = RGBStackingEnv(object_set="set5")
    obs, _ = env.reset(seed=3)
    for _ in range(15):
        obs, *_ = env.step(np.array([0.5, 0.5, -1.0, 0.5, 1.0]))
    scene = env.scene
    ours_seg = scene.segmentation()
    reference = mujoco.Renderer(scene.model, 64, 64)
    for cam in CAMERA_NAMES:
        reference.update_scene(scene.data, camera=cam)
        rgb = reference.render()
        assert (rgb != obs[cam]).any(-1).sum() <= 3  # viewport edge rasterisation
        reference.enable_segmentation_rendering()
        reference.update_scene(scene.data, camera=cam)
        seg = reference.render()
        reference.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        labels = np.zeros_like(geom)
        for k, name in enumerate(scene.object_names, start=1):
            labels[geom == scene.object_geom[name]] = k
        assert (labels != ours_seg[cam]).sum() <= 3
    reference.close()


def test_stacks_built_into_the_initial_state():
    """``stacked``: a program's switch point as an episode's start; same seed, same scene
    otherwise; a colour not in the scene is refused."""
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    plain, _ = env.reset(seed=4)
    plain_green = env.scene.object_pos("green")
    env.reset(seed=4, options={"task": "green-on-red", "stacked": [("red", "blue")]})
    assert is_stacked(env.scene, StackTask("red", "blue"))
    assert not is_stacked(env.scene, StackTask("green", "red"))
    np.testing.assert_allclose(env.scene.object_pos("green"), plain_green, atol=2e-3)
    env.reset(seed=4, options={"stacked": [("red", "blue"), ("green", "red")]})
    assert is_stacked(env.scene, StackTask("green", "red"))
    built = env.scene.get_state()
    env.reset(seed=4, options={"stacked": ["red-on-blue", "green-on-red"]})  # as the CLI says
    np.testing.assert_array_equal(env.scene.get_state(), built)
    with pytest.raises(ValueError, match="magenta.*four-objects"):
        env.reset(seed=4, options={"stacked": [("magenta", "red")]})


def test_start_state_continues_an_episode_from_a_recorded_state():
    """``start_state``: the episode begins exactly where a recorded one was, and runs on from
    there as the recorded one did (to within the solver's warm start: contacts are chaotic)."""
    env = RGBStackingEnv(object_set="set2", render_images=False)
    env.reset(seed=7)
    actions = np.random.default_rng(0).uniform(-1, 1, (40, 5))
    for action in actions[:20]:
        env.step(action)
    state = env.scene.get_state()
    for action in actions[20:]:
        env.step(action)
    later = env.scene.get_state()
    again = RGBStackingEnv(object_set="set2", render_images=False)
    obs, info = again.reset(seed=7, options={"task": "green-on-red", "start_state": state})
    np.testing.assert_array_equal(obs["physics"], state)
    assert info["task"] == "stack green on red" and info["step"] == 0
    for action in actions[20:]:
        again.step(action)
    nq = env.scene.model.nq
    np.testing.assert_allclose(again.scene.get_state()[:nq], later[:nq], atol=2e-3)
    with pytest.raises(ValueError, match="start_state .* without stacked"):
        again.reset(seed=7, options={"start_state": state, "stacked": ["red-on-blue"]})
    with pytest.raises(ValueError, match="physics state has shape"):
        again.reset(seed=7, options={"start_state": state[:-1]})


def test_released_start_puts_the_open_hand_where_a_successful_call_leaves_it():
    """``released``: where a call switched on success leaves the hand - open, over the object
    it stacked last, closing across its faces, the fingers beside its top or just above it,
    touching nothing - with the stacks standing."""
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    heights = []
    for seed in range(8):
        env.reset(seed=seed, options={"task": "green-on-red", "stacked": [("red", "blue")],
                                      "released": True})
        top = env.scene.object_vertices("red")
        tcp = env.scene.tcp_pos()
        np.testing.assert_allclose(tcp[:2], top[:, :2].mean(0), atol=0.008)
        heights.append(tcp[2] - top[:, 2].max())
        # The cube rests on a face: a horizontal axis of it fixes the yaws a grasp closes at.
        axes = env.scene.data.xmat[env.scene.object_body["red"]].reshape(3, 3)
        side = axes[:, np.argmin(np.abs(axes[2]))]
        face_yaw = np.arctan2(side[1], side[0])
        off = (env.scene.tcp_yaw() - face_yaw) % (np.pi / 2)
        assert min(off, np.pi / 2 - off) < np.radians(3)
        assert env.scene.grasped_object() is None and env.scene.opening() > 0.08
        assert is_stacked(env.scene, StackTask("red", "blue"))  # robot-free: nothing touches it
        for _ in range(10):  # still standing when the open hand rises
            env.step(np.array([0.0, 0.0, 1.0, 0.0, -1.0]))
        assert is_stacked(env.scene, StackTask("red", "blue"))
    assert -0.021 < min(heights) < 0.0 < 0.01 < max(heights) < 0.026  # beside it and above it
    with pytest.raises(ValueError, match="released .* give stacked"):
        env.reset(seed=0, options={"released": True})


def test_the_wrist_camera_rides_on_the_hand():
    """The hand's camera sees its own fingers at the same pixels wherever the hand is and
    however it turns; a fixed camera sees them move."""
    from de_distill.sim.arena import WRIST_CAMERA
    from de_distill.sim.scene import GRIPPER_LABEL

    env = RGBStackingEnv(object_set="cubes", cameras=(*CAMERA_NAMES, WRIST_CAMERA))
    obs, _ = env.reset(seed=0)
    assert obs[WRIST_CAMERA].shape == (64, 64, 3) and obs[WRIST_CAMERA].std() > 0
    scene = env.scene
    gripper = {}
    for pose in ((0.55, -0.08, 0.16, 0.0), (0.65, 0.08, 0.13, 1.2)):
        scene.set_hand_pose(np.array(pose[:3]), pose[3])
        mujoco.mj_forward(scene.model, scene.data)
        seen = scene.foreground((WRIST_CAMERA, "front_left"))
        gripper[pose] = {cam: labels == GRIPPER_LABEL for cam, labels in seen.items()}
    first, second = gripper.values()
    assert first[WRIST_CAMERA].mean() > 0.05  # its fingers and palm fill part of the view
    np.testing.assert_array_equal(first[WRIST_CAMERA], second[WRIST_CAMERA])
    assert (first["front_left"] != second["front_left"]).sum() > 20
    env.close()
