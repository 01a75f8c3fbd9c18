import json
import shutil

import numpy as np
import pytest
import torch

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.policy_teacher import load_policy
from de_distill.distill.self_imitation import SelfImitationConfig, self_imitate
from de_distill.sim.env import STATE_NAMES


@pytest.fixture(scope="module")
def anchor(tmp_path_factory):
    """A one-episode views dataset and an untrained executor checkpoint matching it."""
    root = tmp_path_factory.mktemp("si")
    rgb = collect(CollectConfig(out=str(root / "rgb"), episodes=1, use_videos=False),
                  progress=False)
    views = render_dataset(RenderConfig(input=str(rgb), out=str(root / "views")),
                           progress=False)
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig(trained_task="stack red on blue"),
                            dataset_stats=open_dataset(views).meta.stats)
    policy.save_pretrained(root / "policy")
    return views, root / "policy"


def _cfg(anchor, out, **kw) -> SelfImitationConfig:
    views, policy = anchor
    base = dict(policy=str(policy), out=str(out), dataset=(str(views),), pairs=("green-on-red",),
                sets=("cubes",), rounds=1, episodes=2, steps=20, batch_size=16, num_envs=1,
                max_steps=30, eval_episodes=1, mixed_precision="no")
    return SelfImitationConfig(**(base | kw))


def _history(run):
    return json.loads((run / "last" / "train_state.json").read_text())["history"]


def test_runs_checkpoints_and_resumes_reusing_a_collected_round(anchor, tmp_path, capsys):
    run = self_imitate(_cfg(anchor, tmp_path / "run"), progress=False)
    history = _history(run)
    assert [h["round"] for h in history] == [0, 1]
    assert history[1]["rollout_episodes"] == 2 and history[1]["rollout_env_steps"] == 60
    assert history[1]["rollout_successes"] == 0  # an untrained policy: nothing to imitate
    with np.load(run / "rounds" / "round_0.npz") as kept:
        assert kept["images"].shape == (0, 3, 64, 64, 3) and kept["cell"].shape == (0,)
        assert list(kept["episode_cell"]) == ["cubes/green-on-red"] * 2
        assert not kept["episode_success"].any()
    assert {p.name for p in (run / "best").iterdir()} >= {"config.json", "model.safetensors"}
    with pytest.raises(FileExistsError, match="--resume"):
        self_imitate(_cfg(anchor, run), progress=False)
    # round 1 was collected, then the run stopped: resuming trains on it, no new rollouts
    (run / "rounds" / "round_1.npz").write_bytes((run / "rounds" / "round_0.npz").read_bytes())
    stamp = (run / "rounds" / "round_1.npz").stat().st_mtime_ns
    self_imitate(_cfg(anchor, run, rounds=2, resume=True), progress=False)
    assert [h["round"] for h in _history(run)] == [0, 1, 2]
    assert (run / "rounds" / "round_1.npz").stat().st_mtime_ns == stamp
    assert not (run / "rounds" / "round_2.npz").exists()
    capsys.readouterr()
    self_imitate(_cfg(anchor, run, rounds=2, resume=True), progress=False)
    assert f"{run} is complete (2 rounds" in capsys.readouterr().out


def test_the_kept_successes_are_imitated(anchor, tmp_path):
    """A round's successes (here: planted frames whose action is a fixed command) pull the
    policy towards their actions, the BC frames staying in the batch."""
    run = tmp_path / "run"
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (256, 3, 64, 64, 3), dtype=np.uint8)
    state = rng.normal(size=(256, len(STATE_NAMES))).astype(np.float32)
    target = np.array([0.8, -0.8, 0.5, 0.0, 1.0], np.float32)
    (run / "rounds").mkdir(parents=True)
    np.savez(run / "rounds" / "round_0.npz", images=images, state=state,
             action=np.tile(target, (256, 1)), cell=np.array(["cubes/green-on-red"] * 256),
             episode_cell=np.array(["cubes/green-on-red"] * 2),
             episode_success=np.array([True, False]), env_steps=300)

    @torch.no_grad()
    def error(policy) -> float:
        s = (torch.from_numpy(state) - policy.state_mean) / policy.state_std
        velocity, _ = policy.net(torch.from_numpy(images).permute(0, 1, 4, 2, 3), s)
        return float(((velocity - torch.from_numpy(target[:4])) ** 2).mean())

    self_imitate(_cfg(anchor, run, steps=80, lr=1e-3), progress=False)
    before, after = error(load_policy(anchor[1])), error(load_policy(run / "last"))
    assert after < 0.25 * before


@pytest.mark.slow
def test_inverse_success_weighting_favours_the_cell_that_fails(anchor, tmp_path):
    """The same frames kept from two cells with opposite commands: uniform sampling learns
    their average, inverse-success the command of the cell that succeeded 1 time in 10."""
    rng = np.random.default_rng(0)
    images = np.tile(rng.integers(0, 255, (128, 3, 64, 64, 3), dtype=np.uint8), (2, 1, 1, 1, 1))
    state = np.tile(rng.normal(size=(128, len(STATE_NAMES))).astype(np.float32), (2, 1))
    action = np.zeros((256, 5), np.float32)
    action[:128, 0], action[128:, 0], action[:, 4] = 0.8, -0.8, 1.0
    first = {}
    for weighting in ("uniform", "inverse-success"):
        run = tmp_path / weighting
        (run / "rounds").mkdir(parents=True)
        np.savez(run / "rounds" / "round_0.npz", images=images, state=state, action=action,
                 cell=np.array(["cubes/a"] * 128 + ["cubes/b"] * 128),
                 episode_cell=np.array(["cubes/a"] + ["cubes/b"] * 10),
                 episode_success=np.array([True] + [True] + [False] * 9), env_steps=300)
        self_imitate(_cfg(anchor, run, steps=120, lr=1e-3, cell_weighting=weighting),
                     progress=False)
        policy = load_policy(run / "last")
        with torch.no_grad():
            s = (torch.from_numpy(state[:128]) - policy.state_mean) / policy.state_std
            velocity, _ = policy.net(torch.from_numpy(images[:128]).permute(0, 1, 4, 2, 3), s)
        first[weighting] = velocity[:, 0].mean().item()
    # weights 1 and 10: the weighted mean command is (0.8 - 8) / 11 = -0.65
    assert abs(first["uniform"]) < 0.25 and first["inverse-success"] < -0.4


def test_the_anchor_defaults_to_the_policys_training_datasets(anchor, tmp_path):
    views, policy = anchor
    with pytest.raises(ValueError, match="pass the BC datasets"):
        self_imitate(_cfg(anchor, tmp_path / "no_config", dataset=()), progress=False)
    bc_run = tmp_path / "bc_run"
    (bc_run / "best").mkdir(parents=True)
    for f in policy.iterdir():
        (bc_run / "best" / f.name).write_bytes(f.read_bytes())
    second = tmp_path / "second_views"  # a run trained on several datasets anchors on all
    shutil.copytree(views, second)
    (bc_run / "train_config.json").write_text(json.dumps(
        {"dataset": str(views), "more_datasets": [str(second)]}))
    run = self_imitate(_cfg(anchor, tmp_path / "run", policy=str(bc_run / "best"), dataset=(),
                            episodes=1, steps=2), progress=False)
    assert [h["round"] for h in _history(run)] == [0, 1]
    saved = json.loads((run / "self_imitation_config.json").read_text())
    assert saved["anchor_datasets"] == [str(views), str(second)]


def test_cli_errors_are_one_line(anchor, tmp_path, capsys):
    views, policy = anchor
    code = main(["finetune", "--policy", str(policy), "--out", str(tmp_path / "x"),
                 "--noise", "-1", "--dataset", str(views)])
    assert code != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--noise" in err[0]
    code = main(["finetune", "--policy", str(tmp_path), "--out", str(tmp_path / "y")])
    assert code != 0 and "de-distill checkpoint" in capsys.readouterr().err


def test_a_policy_reading_a_camera_the_dataset_lacks_is_refused_before_any_rollout(
        anchor, tmp_path, capsys):
    views, _ = anchor
    ExecutorPolicy(ExecutorConfig(cameras=("front_left", "top"))).save_pretrained(
        tmp_path / "top")
    code = main(["finetune", "--policy", str(tmp_path / "top"), "--out", str(tmp_path / "run"),
                 "--dataset", str(views)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no top views the policy needs" in err[0]
    assert not (tmp_path / "run" / "last").exists()


@pytest.mark.slow
def test_failure_sampling_rolls_out_where_the_policy_failed(anchor, tmp_path):
    """After a round in which green-on-red always succeeded and blue-on-green never did, the
    next round visits the cells by 1 - p (1/32 and 31/32): (nearly) only blue-on-green."""
    run = tmp_path / "run"
    (run / "rounds").mkdir(parents=True)
    np.savez(run / "rounds" / "round_0.npz", images=np.zeros((0, 3, 64, 64, 3), np.uint8),
             state=np.zeros((0, len(STATE_NAMES)), np.float32), action=np.zeros((0, 5), np.float32),
             cell=np.array([], dtype=str),
             episode_cell=np.array(["cubes/green-on-red"] * 30 + ["cubes/blue-on-green"] * 30),
             episode_success=np.array([True] * 30 + [False] * 30), env_steps=0)
    cfg = _cfg(anchor, run, pairs=("green-on-red", "blue-on-green"), rounds=2, episodes=6,
               steps=2, cell_sampling="failure")
    self_imitate(cfg, progress=False)
    history = _history(run)
    assert "rollout_cell_probabilities" not in history[1]  # round 0: no rollouts to go by
    np.testing.assert_allclose(
        list(history[2]["rollout_cell_probabilities"].values()), [1 / 32, 31 / 32])
    with np.load(run / "rounds" / "round_1.npz") as kept:
        visited = list(kept["episode_cell"])
    assert visited.count("cubes/blue-on-green") >= 5  # uniform draws: 3 of 6 expected


def test_program_rollouts_record_every_call_and_the_checks_score_programs(anchor, tmp_path):
    run = self_imitate(_cfg(anchor, tmp_path / "run", programs=("triple-stack",),
                            program_fraction=1.0, max_steps=20, steps=2), progress=False)
    with np.load(run / "rounds" / "round_0.npz") as kept:
        # an untrained policy times out in each call: two calls of 20 steps per episode
        assert list(kept["episode_cell"]) == ["cubes/triple-stack:1",
                                              "cubes/triple-stack:2"] * 2
        assert int(kept["env_steps"]) == 80 and not kept["episode_success"].any()
    assert set(_history(run)[0]["success"]) == {"green-on-red", "triple-stack"}


@pytest.mark.parametrize("argv,message", [
    (["--program", "pyramid"], "unknown program 'pyramid'"),
    (["--program", "triple-stack", "--program-fraction", "2"], "not a fraction"),
    (["--program", "triple-stack", "--algo", "ppo"], "--algo self-imitation only"),
])
def test_bad_program_flags_exit_2_in_one_line(anchor, tmp_path, capsys, argv, message):
    views, policy = anchor
    with pytest.raises(SystemExit) as exc:
        code = main(["finetune", "--policy", str(policy), "--out", str(tmp_path / "x"),
                     "--dataset", str(views), *argv])
        raise SystemExit(code)
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and message in err[0]
    assert not (tmp_path / "x").exists()


def test_relabelling_keeps_every_visited_frame_with_the_experts_action(anchor, tmp_path):
    """DAgger: the untrained policy fails every call, yet each frame it saw is kept, labelled
    by the scripted expert, whose velocities are mostly exactly 0 (turning, waiting) or +-1
    (saturated), never so the untrained policy's Gaussian ones."""
    run = self_imitate(_cfg(anchor, tmp_path / "run", relabel="scripted", steps=2),
                       progress=False)
    with np.load(run / "rounds" / "round_0.npz") as kept:
        assert not kept["episode_success"].any()
        assert len(kept["images"]) == len(kept["action"]) == int(kept["env_steps"]) == 60
        assert np.isin(kept["action"][:, :4], [-1.0, 0.0, 1.0]).mean() > 0.5
    with pytest.raises(ValueError, match="cell-weighting uniform"):
        self_imitate(_cfg(anchor, tmp_path / "x", relabel="scripted",
                          cell_weighting="inverse-success"), progress=False)
