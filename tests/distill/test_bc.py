import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from de_distill.cli import main
from de_distill.datasets.reading import open_dataset
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.batches import frame_batch
from de_distill.distill.bc import TrainConfig, train
from de_distill.distill.checkpoints import load_trained_weights
from de_distill.distill.dagger import dagger_round
from de_distill.distill.frame_cache import FrameCache
from de_distill.distill.policy_teacher import PRETRAINED_DIR, load_policy
from de_distill.sim import StackTask
from de_distill.sim.env import STATE_NAMES
from de_distill.sim.task import is_stacked
from de_distill.teachers import Teacher


def _history(run):
    return json.loads((run / "last" / "train_state.json").read_text())


def _losses(policy, rendered) -> tuple[float, float]:
    """BC loss over every frame of the dataset: the trained policy's and an untrained one's."""
    dataset = open_dataset(rendered)
    cache = FrameCache.build(dataset, policy.config.cameras)
    batch = frame_batch(cache, torch.arange(len(cache)), policy.config.cameras)
    fresh = type(policy)(policy.config, dataset_stats=dataset.meta.stats)
    policy.eval()
    fresh.eval()
    with torch.no_grad():
        return float(policy.forward(batch)[0]), float(fresh.forward(batch)[0])


@pytest.mark.slow
def test_bc_lowers_the_loss_and_resumes(views, tmp_path, capsys):
    run = tmp_path / "run"
    cfg = TrainConfig(dataset=str(views), out=str(run), steps=60, batch_size=32,
                      eval_every=30, eval_episodes=1, eval_max_steps=30, lr=3e-3)
    train(cfg, progress=False)
    first = _history(run)
    assert first["step"] == 60 and len(first["history"]) == 2
    assert (run / "best" / "model.safetensors").exists() and list((run / "tb").iterdir())
    with pytest.raises(FileExistsError):
        train(cfg, progress=False)
    # Loss on the training data drops well below the untrained network's.
    trained, untrained = _losses(load_policy(run / "last"), views)
    assert trained < 0.7 * untrained
    # Resume continues from the last checkpoint to the new step count.
    cfg.steps, cfg.resume = 90, True
    train(cfg, progress=False)
    assert _history(run)["step"] == 90 and len(_history(run)["history"]) == 3
    # Resuming a finished run changes nothing and says so; with other settings it is refused.
    saved = (run / "last" / "model.safetensors").read_bytes()
    capsys.readouterr()
    train(cfg, progress=False)
    assert f"{run} is complete (90 steps" in capsys.readouterr().out
    assert _history(run)["step"] == 90 and len(_history(run)["history"]) == 3
    assert (run / "last" / "model.safetensors").read_bytes() == saved
    cfg.lr = 1e-2
    with pytest.raises(ValueError, match=r"finished with other settings: lr 0.003 \(now 0.01\)"):
        train(cfg, progress=False)


@pytest.mark.slow
def test_ema_decay_publishes_the_average_and_trains_and_resumes_as_without_it(views, tmp_path):
    common = dict(dataset=str(views), batch_size=16, eval_every=0, final_eval=False, lr=3e-3)
    plain, averaged = tmp_path / "plain", tmp_path / "ema"

    def both(steps: int, resume: bool = False) -> tuple[dict, dict, dict]:
        train(TrainConfig(out=str(plain), steps=steps, resume=resume, **common), progress=False)
        train(TrainConfig(out=str(averaged), steps=steps, resume=resume, ema_decay=0.9,
                          **common), progress=False)
        trained = load_policy(averaged / "last")
        load_trained_weights(averaged / "last", trained)
        return (load_policy(plain / "last").state_dict(), trained.state_dict(),
                load_policy(averaged / "last").state_dict())

    for steps, resume in ((20, False), (30, True)):
        without, trained, published = both(steps, resume)
        # The average does not touch training: the weights the run trains are the plain run's,
        # also after a resume (which goes on from them, not from the published average).
        assert trained.keys() == without.keys()
        assert all(torch.equal(trained[k], without[k]) for k in trained)
        assert any(not torch.equal(published[k], trained[k]) for k in trained)
        assert _history(averaged)["ema_updates"] == steps
        best = load_policy(averaged / "best").state_dict()
        assert all(torch.equal(best[k], published[k]) for k in published)
    average, untrained = _losses(load_policy(averaged / "last"), views)
    assert average < 0.9 * untrained
    with pytest.raises(RuntimeError, match="does not keep the trained weights"):
        load_trained_weights(averaged / "last", ExecutorPolicy(ExecutorConfig(keypoints=4)))
    with pytest.raises(ValueError, match=r"trained with --ema-decay 0.9, not 0.0; resume with"):
        train(TrainConfig(out=str(averaged), steps=40, resume=True, **common), progress=False)


@pytest.mark.slow
def test_bf16_autocast_trains_with_float32_weights_and_bad_modes_are_refused(views, tmp_path):
    run = tmp_path / "bf16"
    train(TrainConfig(dataset=str(views), out=str(run), steps=30, batch_size=16,
                      eval_every=0, eval_episodes=1, eval_max_steps=30, lr=3e-3,
                      mixed_precision="bf16"),
          progress=False)
    policy = load_policy(run / "last")
    assert all(p.dtype == torch.float32 for p in policy.parameters())
    trained, untrained = _losses(policy, views)
    assert trained < 0.7 * untrained
    assert json.loads((run / "train_config.json").read_text())["bf16_autocast"] is True
    with pytest.raises(ValueError, match="--mixed-precision 'fp16'"):
        train(TrainConfig(dataset=str(views), out=str(tmp_path / "bad"),
                          mixed_precision="fp16"), progress=False)
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_init_from_starts_at_the_checkpoint_and_refuses_a_mismatch(source, views, tmp_path):
    first = tmp_path / "first"
    train(TrainConfig(dataset=str(views), out=str(first), steps=40, batch_size=32,
                      eval_every=0, eval_episodes=1, eval_max_steps=30, lr=3e-3), progress=False)
    start = load_policy(first / "last")
    # lr 0: the continued run's weights stay exactly those it started from (a fresh network
    # from the same seed would differ), and so its loss is the trained one.
    again = tmp_path / "again"
    train(TrainConfig(dataset=str(views), out=str(again), steps=1, batch_size=8,
                      eval_every=0, eval_episodes=1, eval_max_steps=30, lr=0.0, seed=5,
                      init_from=str(first / "last")), progress=False)
    continued = load_policy(again / "last")
    for name, value in start.state_dict().items():
        assert torch.equal(continued.state_dict()[name], value), name
    trained, untrained = _losses(continued, views)
    assert trained < 0.7 * untrained
    # The shipped teacher sees RGB: refused for an executor on dispatcher views, nothing written.
    assert main(["train", "--dataset", str(views), "--out", str(tmp_path / "bad"),
                 "--init-from", "pretrained"]) == 2
    assert not (tmp_path / "bad").exists()
    with pytest.raises(ValueError, match="--init-from .* is a de_monolithic on rgb"):
        train(TrainConfig(dataset=str(views), out=str(tmp_path / "bad"),
                          init_from="pretrained"), progress=False)
    with pytest.raises(ValueError, match="--init-from: .* is not a de-distill checkpoint"):
        train(TrainConfig(dataset=str(views), out=str(tmp_path / "bad"),
                          init_from=str(tmp_path)), progress=False)
    # ...and accepted for a monolithic student on RGB, which then acts with its weights.
    mono = tmp_path / "mono"
    train(TrainConfig(dataset=str(source), out=str(mono), arch="monolithic", steps=1,
                      batch_size=8, eval_every=0, eval_episodes=1, eval_max_steps=30, lr=0.0,
                      init_from="pretrained"), progress=False)
    shipped, copied = load_policy(PRETRAINED_DIR), load_policy(mono / "last")
    assert all(torch.equal(copied.state_dict()[k], v) for k, v in shipped.state_dict().items())


@pytest.mark.slow
def test_dagger_grows_the_dataset(views, tmp_path):
    run = tmp_path / "dagger"
    train(TrainConfig(dataset=str(views), out=str(run), steps=20, batch_size=16,
                      eval_every=0, eval_episodes=1, eval_max_steps=30, dagger_rounds=1,
                      dagger_episodes=1, dagger_max_steps=30,
                      dagger_steps=10), progress=False)
    events = {}
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tb"))
    acc.Reload()
    for scalar in acc.Tags()["scalars"]:
        events[scalar] = [e.value for e in acc.Scalars(scalar)]
    total = sum(episode["length"] for episode in json.loads(
        (views / "meta" / "de_distill.json").read_text())["episodes"])
    assert events["dagger/frames"][0] > total
    assert _history(run)["step"] == 30
    # Rounds are kept on disk: a resumed run reloads round 0 and goes on with round 1.
    round0 = run / "dagger" / "round_0_rank0.npz"
    kept = round0.read_bytes()
    with np.load(round0) as saved:
        assert len(saved["action"]) == events["dagger/frames"][0] - total == 30  # one episode
    train(TrainConfig(dataset=str(views), out=str(run), steps=20, batch_size=16,
                      eval_every=0, eval_episodes=1, eval_max_steps=30, dagger_rounds=2,
                      dagger_episodes=1, dagger_max_steps=30,
                      dagger_steps=10, resume=True), progress=False)
    assert round0.read_bytes() == kept and (run / "dagger" / "round_1_rank0.npz").is_file()
    assert _history(run)["step"] == 40


STARTS: list[bool] = []
"""Whether blue stood on green when each episode of :func:`make_start_recorder` began."""


class _StartRecorder(Teacher):
    """Idle; records at each reset whether blue stands on green."""

    name = "start-recorder"

    def bind(self, env):
        self.env = env

    def reset(self, task):
        STARTS.append(is_stacked(self.env.scene, StackTask("blue", "green"), ignore_robot=True))

    def act(self, observation):
        return np.zeros(5, dtype=np.float32)


def make_start_recorder() -> Teacher:
    return _StartRecorder()


def test_dagger_stacked_starts_every_second_episode_at_the_switch_point(views, tmp_path):
    """``--dagger-stacked blue-on-green``: the odd DAgger episodes start at triple stack's
    second call, the even ones at a single pair's start; a stack the scene cannot hold is
    refused before anything is written."""
    stats = open_dataset(views).meta.stats
    policy = ExecutorPolicy(ExecutorConfig(cameras=("front_left", "front_right", "back_left")),
                            dataset_stats=stats)
    STARTS.clear()
    images, _, actions, _ = dagger_round(policy, "plugin:tests.distill.test_bc:make_start_recorder",
                                         ("cubes",), StackTask("red", "blue"), 2, seed=0,
                                         stacked=("blue-on-green",), max_steps=20)
    assert STARTS == [False, True] and len(images) == len(actions) == 2 * 20
    assert main(["train", "--dataset", str(views), "--out", str(tmp_path / "bad"),
                 "--dagger-rounds", "1", "--dagger-stacked", "magenta-on-green"]) == 2
    assert not (tmp_path / "bad").exists()


def test_network_size_flags_build_and_save_that_network(views, tmp_path, capsys):
    run = tmp_path / "sized"
    assert main(["train", "--dataset", str(views), "--out", str(run), "--steps", "1",
                 "--batch-size", "8", "--eval-every", "0", "--no-final-eval",
                 "--channels", "4", "8", "12", "--embedding-dim", "16", "--yaw-bins", "5",
                 "--keypoints", "3"]) == 0
    policy = load_policy(run / "last")
    assert policy.config.channels == (4, 8, 12) and policy.config.embedding_dim == 16
    net = policy.net
    assert net.project.out_features == 16 and net.blocks[-1].down.out_channels == 12
    assert net.keypoints.maps.in_channels == 4 and net.keypoints.maps.out_channels == 3
    # each camera: its 16-D embedding and 3 keypoints' (x, y)
    cameras = len(policy.config.cameras)
    assert net.mlp[0].in_features == (16 + 6) * cameras + policy.config.state_dim
    assert policy.config.yaw_bins == 5 and net.mlp[-1].out_features == 5 + 5
    saved = json.loads((run / "train_config.json").read_text())
    assert saved["yaw_bins"] == 5 and saved["keypoints"] == 3
    assert main(["train", "--dataset", str(views), "--out", str(tmp_path / "even"),
                 "--yaw-bins", "4"]) == 2
    assert "yaw_bins must be 0 or odd" in capsys.readouterr().err
    assert not (tmp_path / "even").exists()


def test_init_from_keeps_the_checkpoints_size_and_refuses_another(views, tmp_path, capsys):
    sized = tmp_path / "sized"
    flags = ["--dataset", str(views), "--steps", "1", "--batch-size", "8", "--eval-every", "0",
             "--no-final-eval"]
    assert main(["train", *flags, "--out", str(sized), "--channels", "4", "8", "12",
                 "--embedding-dim", "16"]) == 0
    for name, size in (("same", ["--channels", "4", "8", "12"]), ("kept", [])):
        assert main(["train", *flags, "--out", str(tmp_path / name), "--init-from",
                     str(sized / "last"), *size]) == 0
        config = load_policy(tmp_path / name / "last").config
        assert config.channels == (4, 8, 12) and config.embedding_dim == 16
        saved = json.loads((tmp_path / name / "train_config.json").read_text())
        assert saved["channels"] == [4, 8, 12] and saved["embedding_dim"] == 16  # as built
    capsys.readouterr()
    assert main(["train", *flags, "--out", str(tmp_path / "bad"), "--init-from",
                 str(sized / "last"), "--embedding-dim", "8"]) == 2
    err = capsys.readouterr().err
    assert "has embedding_dim 16, not the 8" in err and "leave --embedding-dim out" in err
    assert main(["train", *flags, "--out", str(tmp_path / "bad"), "--init-from",
                 str(sized / "last"), "--keypoints", "4"]) == 2
    assert "has keypoints 0, not the 4" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_train_bad_inputs(source, views, tmp_path, capsys):
    assert main(["train", "--dataset", str(source), "--arch", "executor",
                 "--out", str(tmp_path / "r")]) == 2
    assert "needs dispatcher views" in capsys.readouterr().err
    assert main(["train", "--dataset", str(views), "--arch", "monolithic",
                 "--out", str(tmp_path / "r")]) == 2
    assert "needs raw RGB" in capsys.readouterr().err
    assert main(["train", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "r")]) == 2


@pytest.mark.slow
def test_data_parallel_training_under_torchrun(views, tmp_path):
    """`torchrun` (or `accelerate launch`) runs the same training data-parallel, unchanged."""
    run = tmp_path / "ddp"
    env = dict(os.environ, ACCELERATE_USE_CPU="true", OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "-m",
         "de_distill.cli", "train", "--dataset", str(views), "--out", str(run),
         "--steps", "20", "--eval-every", "20", "--eval-episodes", "1", "--eval-max-steps", "30",
         "--batch-size", "16"],
        env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    state = _history(run)
    assert state["processes"] == 2 and state["step"] == 20
    load_policy(run / "best")


def test_a_student_of_wrist_views_acts_without_a_recorded_wrist_image(source, tmp_path):
    """Trained on ``render --extra-cameras wrist``, the student has four cameras; acting in an
    environment that renders only the benchmark's three, its dispatcher views the hand's
    camera from the physics - and refuses the colour backend, which has no empty workspace of
    a moving camera."""
    from de_distill.datasets.render import RenderConfig, render_dataset
    from de_distill.distill.policy_teacher import StudentTeacher
    from de_distill.sim import RGBStackingEnv
    from de_distill.sim.arena import CAMERA_NAMES, WRIST_CAMERA
    from de_distill.teachers import make_teacher

    rendered = render_dataset(RenderConfig(input=str(source), out=str(tmp_path / "wv"),
                                           extra_cameras=(WRIST_CAMERA,)), progress=False)
    train(TrainConfig(dataset=str(rendered), out=str(tmp_path / "run"), steps=4, batch_size=8,
                      eval_every=0, final_eval=False), progress=False)
    policy = load_policy(tmp_path / "run" / "last")
    assert policy.config.cameras == (*CAMERA_NAMES, WRIST_CAMERA)
    env = RGBStackingEnv(object_set="cubes")
    obs, _ = env.reset(seed=1)
    assert WRIST_CAMERA not in obs
    teacher = StudentTeacher(policy)
    teacher.bind(env)
    teacher.reset(StackTask())
    expert = make_teacher("scripted")
    expert.bind(env)
    expert.reset(StackTask())
    for _ in range(40):  # the expert's hand goes down to red
        obs = env.step(expert.act(obs))[0]
    views = teacher.inputs(obs)
    red = env.scene.object_names.index("red") + 1
    np.testing.assert_array_equal(views[WRIST_CAMERA][..., 0] > 0,
                                  env.scene.segmentation((WRIST_CAMERA,))[WRIST_CAMERA] == red)
    assert (views[WRIST_CAMERA][..., 0] > 0).sum() > 20  # red under the hand fills its view
    assert teacher.act(obs).shape == (5,)
    colour = StudentTeacher(policy, "color")
    colour.bind(env)
    with pytest.raises(ValueError, match="wrist camera moves with the hand"):
        colour.reset(StackTask())
    env.close()


def test_chunk_size_trains_a_chunking_executor_that_acts_and_refuses_what_it_cannot(
        views, tmp_path, capsys):
    """``--chunk-size 4``: the network fits each frame's next four actions (its loss on them
    falls) and keeps the size through --init-from, which takes a new --shift; it acts in the
    simulator one action a step; DAgger, classified yaw rates and fine-tuning refuse it in one
    line."""
    from de_distill.distill.policy_teacher import StudentTeacher
    from de_distill.distill.training_data import episode_ends
    from de_distill.sim import RGBStackingEnv

    flags = ["--dataset", str(views), "--batch-size", "32", "--eval-every", "0",
             "--no-final-eval", "--chunk-size", "4"]
    run = tmp_path / "chunked"
    assert main(["train", *flags, "--out", str(run), "--steps", "60", "--lr", "3e-3"]) == 0
    policy = load_policy(run / "last")
    assert policy.config.chunk_size == 4 and policy.net.mlp[-1].out_features == 5 * 4
    assert json.loads((run / "train_config.json").read_text())["chunk_size"] == 4
    dataset = open_dataset(views)
    cache = FrameCache.build(dataset, policy.config.cameras)
    batch = frame_batch(cache, torch.arange(len(cache)), policy.config.cameras,
                        episode_ends([list(dataset.meta.episodes["length"])]), 4)
    fresh = ExecutorPolicy(policy.config, dataset_stats=dataset.meta.stats).eval()
    with torch.no_grad():
        assert policy.eval().forward(batch)[0] < 0.7 * fresh.forward(batch)[0]
    kept = tmp_path / "kept"
    assert main(["train", *flags[:-2], "--out", str(kept), "--steps", "1", "--shift", "0",
                 "--loss", "l1", "--init-from", str(run / "last")]) == 0
    assert load_policy(kept / "last").config.chunk_size == 4
    assert (policy.config.train_shift, load_policy(kept / "last").config.train_shift) == (3, 0)
    assert (policy.config.train_loss, load_policy(kept / "last").config.train_loss) == ("mse",
                                                                                       "l1")
    env = RGBStackingEnv(object_set="cubes")
    obs, _ = env.reset(seed=1)
    teacher = StudentTeacher(policy)
    teacher.bind(env)
    teacher.reset(StackTask())
    for _ in range(5):
        action = teacher.act(obs)
        assert action.shape == (5,) and np.all(np.abs(action[:4]) <= 1)
        obs = env.step(action)[0]
    assert len(policy._chunks) == 4
    env.close()
    capsys.readouterr()
    for name, more, message in (
            ("dagger", ["--dagger-rounds", "1"], "--chunk-size with --dagger-rounds"),
            ("yaw", ["--yaw-bins", "5"], "yaw_bins classify the current yaw rate only")):
        assert main(["train", *flags, "--out", str(tmp_path / name), *more]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / name).exists()
    assert main(["finetune", "--policy", str(run / "last"), "--out", str(tmp_path / "ft")]) == 2
    assert "predicts chunks of 4 actions" in capsys.readouterr().err
    assert not (tmp_path / "ft").exists()


def test_state_delta_trains_on_the_states_change_and_refuses_what_it_cannot(views, tmp_path,
                                                                             capsys):
    """``--state-delta 2``: the network reads the state and its change over two steps,
    standardised by that change's spread over the dataset's frames (within each episode),
    kept through --init-from; DAgger and fine-tuning, which give one state a frame, refuse it
    in one line."""
    from de_distill.distill.training_data import earlier_frames, episode_starts

    flags = ["--dataset", str(views), "--batch-size", "8", "--eval-every", "0",
             "--no-final-eval", "--steps", "2"]
    run = tmp_path / "delta"
    assert main(["train", *flags, "--out", str(run), "--state-delta", "2"]) == 0
    policy = load_policy(run / "last")
    assert policy.config.state_delta == 2
    assert policy.net.mlp[0].in_features == 8 * len(policy.config.cameras) + 2 * len(STATE_NAMES)
    assert json.loads((run / "train_config.json").read_text())["state_delta"] == 2
    dataset = open_dataset(views)
    state = torch.as_tensor(np.stack(dataset.hf_dataset["observation.state"])).float()
    every = torch.arange(len(state))
    earlier = earlier_frames(every, episode_starts([list(dataset.meta.episodes["length"])]), 2)
    torch.testing.assert_close(policy.state_delta_std,
                               (state - state[earlier]).std(0).clamp_min(1e-3))
    kept = tmp_path / "kept"
    assert main(["train", *flags, "--out", str(kept), "--init-from", str(run / "last")]) == 0
    assert load_policy(kept / "last").config.state_delta == 2
    torch.testing.assert_close(load_policy(kept / "last").state_delta_std,
                               policy.state_delta_std)
    capsys.readouterr()
    for name, more, message in (
            ("dagger", ["--state-delta", "2", "--dagger-rounds", "1"],
             "--state-delta with --dagger-rounds"),
            ("other", ["--init-from", str(run / "last"), "--state-delta", "0"],
             "has state_delta 2, not the 0")):
        assert main(["train", *flags, "--out", str(tmp_path / name), *more]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / name).exists()
    assert main(["finetune", "--policy", str(run / "last"), "--out", str(tmp_path / "ft")]) == 2
    assert "reads the state's change over 2 steps" in capsys.readouterr().err
    assert not (tmp_path / "ft").exists()
