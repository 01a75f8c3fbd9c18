import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from de_distill.dispatcher import scene_dispatcher
from de_distill.eval.lerobot_env import LeRobotStackingEnv, RGBStackingEnvConfig
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.env import STATE_NAMES
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import run_episode
from tests.sim.helpers import stacked_cubes

SEED = 100_000


@pytest.mark.slow
def test_lerobot_eval_runs_a_lerobot_policy_in_our_simulator(act_dir, tmp_path):
    """LeRobot's own command, with no flag but --env.type (the plug-in distribution is found
    by its name): the same episodes as our rollouts of the same policy on the same seeds,
    reward for reward."""
    lerobot_eval = Path(sys.executable).with_name("lerobot-eval")
    out = tmp_path / "eval"
    subprocess.run([str(lerobot_eval), "--env.type=rgb_stacking", "--env.task=green-on-red",
                    "--env.episode_length=15", f"--policy.path={act_dir}",
                    "--eval.n_episodes=2", "--eval.batch_size=1", "--policy.device=cpu",
                    f"--seed={SEED}", f"--output_dir={out}"],
                   check=True, capture_output=True, cwd=tmp_path,
                   env=os.environ | {"HF_HUB_OFFLINE": "1"})
    metrics = json.loads((out / "eval_info.json").read_text())["per_task"][0]["metrics"]
    env = RGBStackingEnv(object_set="cubes", max_steps=15)
    policy = make_teacher(f"lerobot:{act_dir}")
    policy.bind(env)
    ours = [run_episode(env, policy, seed=SEED + i, task=StackTask("green", "red"))
            for i in range(2)]
    np.testing.assert_allclose(metrics["sum_rewards"], [r.episode_return for r in ours],
                               rtol=1e-5)
    assert metrics["successes"] == [r.success for r in ours]
    assert len(list((out / "videos").rglob("*.mp4"))) == 2


def test_success_is_the_benchmarks_criterion_as_a_python_bool():
    env = LeRobotStackingEnv(task="red-on-blue", max_steps=40)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"pixels", "agent_pos"} and set(obs["pixels"]) == set(env.cameras)
    assert env.observation_space.contains(obs) and info == {"is_success": False}
    assert env.task == env.task_description == "stack red on blue"
    stacked_cubes(env._env, "red", "blue")
    for _ in range(15):
        obs, _, terminated, _, info = env.step(np.array([0, 0, 0, 0, -1.0], np.float32))
        if terminated:
            break
    assert terminated and info["is_success"] is True
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


def test_dispatcher_views_as_observations():
    """``representation=mask+edge``: the pixels are the dispatcher's views of the task, the
    hand's camera's too; the state is the simulator's, from the same seed's initial state."""
    cameras = ("front_left", "wrist")
    env = LeRobotStackingEnv(task="green-on-red", representation="mask+edge", backend="sim",
                             cameras=cameras)
    obs, _ = env.reset(seed=3)
    plain = RGBStackingEnv(cameras=cameras)
    raw, _ = plain.reset(seed=3, options={"task": StackTask("green", "red")})
    dispatcher = scene_dispatcher(plain.scene, "sim", "mask+edge", "silhouette", cameras)
    dispatcher.set_task("stack green on red")
    views = dispatcher.views({c: raw[c] for c in cameras}, raw["physics"])
    for cam in cameras:
        np.testing.assert_array_equal(obs["pixels"][cam], views[cam])
        assert obs["pixels"][cam][..., 2].any()  # the edge channel
    assert not np.array_equal(obs["pixels"]["wrist"], obs["pixels"]["front_left"])
    np.testing.assert_array_equal(obs["agent_pos"], raw["state"])


@pytest.mark.parametrize("kwargs,message", [
    ({"task": "red-on-red"}, "cannot stack red on itself"),
    ({"object_set": "set9"}, "set9"),
    ({"representation": "depth"}, "unknown representation"),
    ({"representation": "mask", "backend": "lidar"}, "unknown backend"),
    ({"cameras": ["top"]}, "choose from"),
    ({"cameras": ["front_left", "wrist"], "representation": "mask+edge"}, "--env.backend=sim"),
])
def test_bad_settings_are_one_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RGBStackingEnvConfig(**kwargs)


def test_config_features_follow_lerobots_conventions():
    from lerobot.envs.utils import env_to_policy_features

    features = env_to_policy_features(RGBStackingEnvConfig(cameras=["front_left", "wrist"]))
    assert {k: tuple(f.shape) for k, f in features.items()} == {
        "action": (5,), "observation.state": (len(STATE_NAMES),),
        "observation.images.front_left": (3, 64, 64),
        "observation.images.wrist": (3, 64, 64)}
