"""The students as LeRobot plug-in policies: trained by ``lerobot-train``, evaluated by
``lerobot-eval`` on raw RGB frames through their saved dispatcher processor."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from safetensors.torch import load_file

from de_distill.cli import main
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.checkpoints import migrate_checkpoint, save_checkpoint
from de_distill.distill.policy_teacher import load_policy
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.arena import CAMERA_NAMES, WRIST_CAMERA
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import run_episode

SEED = 100_000
BIN = Path(sys.executable).parent
ENV = os.environ | {"HF_HUB_OFFLINE": "1"}


def _lerobot(command: str, *flags: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / command), *flags], capture_output=True, text=True,
                          cwd=cwd, env=ENV)


@pytest.mark.slow
@pytest.mark.parametrize("chunk", [1, 4])
def test_lerobot_train_trains_our_executor_and_de_distill_runs_the_result(source, tmp_path,
                                                                          chunk):
    """``lerobot-train --policy.type=de_executor`` on silhouette views: the policy takes the
    views' dispatcher settings and state statistics from the dataset, saves its processors
    (the dispatcher step calibrated for silhouettes) and loads as ``checkpoint:`` in
    ``de-distill eval``; with ``--policy.chunk_size`` LeRobot's dataset hands it each frame's
    next actions (its ``action_delta_indices``)."""
    views = render_dataset(RenderConfig(input=str(source), out=str(tmp_path / "views"),
                                        edges="silhouette"), progress=False)
    out = tmp_path / "train"
    done = _lerobot("lerobot-train", "--policy.type=de_executor", "--dataset.repo_id=local/v",
                    f"--dataset.root={views}", "--policy.push_to_hub=false",
                    "--policy.device=cpu", "--steps=4", "--batch_size=4", "--num_workers=0",
                    "--save_freq=4", "--log_freq=1", f"--output_dir={out}",
                    "--wandb.enable=false", f"--policy.chunk_size={chunk}", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    model = out / "checkpoints" / "last" / "pretrained_model"
    policy = load_policy(model)
    assert policy.config.chunk_size == chunk and policy.net.mlp[-1].out_features == 5 * chunk
    assert (policy.config.representation, policy.config.edge_method,
            policy.config.backend) == ("mask+edge", "silhouette", "sim")
    stats = open_dataset(views).meta.stats["observation.state"]
    np.testing.assert_allclose(policy.state_mean.numpy(), np.asarray(stats["mean"]), rtol=1e-5)
    step = json.loads((model.parent / "training_state" / "training_step.json").read_text())
    assert step["step"] == 4
    steps = json.loads((model / "policy_preprocessor.json").read_text())["steps"]
    assert steps[0]["registry_name"] == "de_distill_dispatcher"
    assert steps[0]["config"]["edge_method"] == "silhouette"
    calibration = load_file(model / steps[0]["state_file"])
    assert set(calibration) == {f"empty.{c}" for c in policy.config.cameras}
    train_cfg = json.loads((model / "train_config.json").read_text())
    assert train_cfg["scheduler"]["decay_lr"] == pytest.approx(0.1 * train_cfg["scheduler"]
                                                               ["peak_lr"])
    assert main(["eval", "--policy", f"checkpoint:{model}", "--sets", "cubes", "--pairs",
                 "red-on-blue", "--episodes", "1", "--max-steps", "30", "--videos", "0",
                 "--out", str(tmp_path / "eval")]) == 0
    cells = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert [c["episodes"] for c in cells] == [1]


@pytest.fixture(scope="module")
def student(views, tmp_path_factory) -> Path:
    """An (untrained) executor checkpoint saved by de-distill, with the dataset's statistics."""
    path = tmp_path_factory.mktemp("student") / "best"
    config = ExecutorConfig(cameras=("front_left", "front_right", "back_left"))
    save_checkpoint(path, ExecutorPolicy(config, dataset_stats=open_dataset(views).meta.stats))
    return path


def _lerobot_eval_rewards(policy: Path, tmp_path: Path, *flags: str) -> list[float]:
    tmp_path.mkdir()
    out = tmp_path / "eval"
    done = _lerobot("lerobot-eval", "--env.type=rgb_stacking", "--env.task=green-on-red",
                    "--env.episode_length=15", f"--policy.path={policy}",
                    "--eval.n_episodes=2", "--eval.batch_size=1", f"--seed={SEED}",
                    f"--output_dir={out}", *flags, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads((out / "eval_info.json").read_text())["per_task"][0]["metrics"][
        "sum_rewards"]


def _our_rewards(spec: str) -> list[float]:
    env = RGBStackingEnv(object_set="cubes", max_steps=15)
    policy = make_teacher(spec)
    policy.bind(env)
    return [run_episode(env, policy, seed=SEED + i, task=StackTask("green", "red")).episode_return
            for i in range(2)]


@pytest.mark.slow
def test_lerobot_eval_runs_a_de_distill_checkpoint_on_rgb_frames(student, tmp_path):
    """RGB observations through the saved dispatcher processor = our rollouts with the
    colour backend; views from the env pass through it = our rollouts with the sim backend.
    Reward for reward, same seeds."""
    np.testing.assert_allclose(_lerobot_eval_rewards(student, tmp_path / "rgb"),
                               _our_rewards(f"checkpoint:{student}#color"), rtol=1e-5)
    np.testing.assert_allclose(
        _lerobot_eval_rewards(student, tmp_path / "views", "--env.representation=mask+edge",
                              "--env.backend=sim", "--env.edge_method=canny"),
        _our_rewards(f"checkpoint:{student}"), rtol=1e-5)


@pytest.mark.slow
def test_lerobot_eval_runs_an_executor_of_the_hands_camera(views, tmp_path):
    """A four-camera executor (the benchmark's three and the wrist) in ``lerobot-eval
    --env.cameras`` naming the wrist, the sim backend's views = our rollouts of it, which
    view the wrist from the physics. Reward for reward, same seeds."""
    path = tmp_path / "wrist" / "best"
    config = ExecutorConfig(cameras=(*CAMERA_NAMES, WRIST_CAMERA), edge_method="silhouette")
    save_checkpoint(path, ExecutorPolicy(config, dataset_stats=open_dataset(views).meta.stats))
    cameras = ",".join(config.cameras)
    np.testing.assert_allclose(
        _lerobot_eval_rewards(path, tmp_path / "eval", "--env.representation=mask+edge",
                              "--env.backend=sim", f"--env.cameras=[{cameras}]"),
        _our_rewards(f"checkpoint:{path}"), rtol=1e-5)


def test_migrate_adds_processors_and_leaves_the_weights(student, tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    for name in ("config.json", "model.safetensors"):
        (old / name).write_bytes((student / name).read_bytes())
    migrate_checkpoint(old)
    for name in ("policy_preprocessor.json", "policy_postprocessor.json"):
        assert (old / name).read_text() == (student / name).read_text()
    assert (old / "model.safetensors").read_bytes() == (student / "model.safetensors").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]  # nothing left beside it
