import json
import math

import numpy as np
import pytest
import torch

from de_distill.cli import main
from de_distill.distill import ExecutorConfig, ExecutorPolicy, MonolithicConfig, MonolithicPolicy
from de_distill.distill.actor_critic import ActorCritic
from de_distill.distill.policy_teacher import load_policy
from de_distill.distill.ppo import (
    FinetuneConfig,
    absorbing_success,
    advantages,
    clipped_surrogate,
    finetune,
)
from de_distill.distill.rl_env import PRIVILEGED_NAMES, RandomTask, make_finetune_env
from de_distill.sim.env import STATE_NAMES, RGBStackingEnv
from de_distill.sim.objects import COLOURS


@pytest.fixture(scope="module")
def bc_policy(tmp_path_factory):
    """A small (untrained) executor checkpoint standing in for a BC run's best/."""
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("bc") / "best"
    ExecutorPolicy(ExecutorConfig(trained_task="stack red on blue")).save_pretrained(path)
    return path


def test_gae_matches_hand_computed_values():
    cfg = FinetuneConfig(policy="", out="", gamma=0.5, gae_lambda=0.5)
    values = torch.tensor([[1.0, 2.0, 3.0]])
    next_values = torch.tensor([[2.0, 10.0, 4.0]])
    rewards = torch.ones(1, 3)
    done = torch.tensor([[False, True, False]])
    # terminated at t=1: delta = [1, -1, 0]; A2 = 0, A1 = -1, A0 = 1 + 0.25 * -1
    adv, target = advantages(cfg, values, next_values, rewards, done, done.clone())
    torch.testing.assert_close(adv, torch.tensor([[0.75, -1.0, 0.0]]))
    torch.testing.assert_close(target, torch.tensor([[1.75, 1.0, 3.0]]))
    # truncated at t=1: the trace is cut but V(final obs) = 10 is bootstrapped
    adv, _ = advantages(cfg, values, next_values, rewards, done, torch.zeros_like(done))
    torch.testing.assert_close(adv, torch.tensor([[2.0, 4.0, 0.0]]))


def test_clipped_surrogate_and_absorbing_success_hand_computed():
    log_ratio = torch.log(torch.tensor([0.5, 1.5, 1.0]))
    adv = torch.tensor([1.0, 1.0, -2.0])
    # min(0.5, 0.8) = 0.5; min(1.5, 1.2) = 1.2; min(-2, -2) = -2  -> loss = -mean = 0.1
    torch.testing.assert_close(clipped_surrogate(log_ratio, adv, 0.2), torch.tensor(0.1))
    rewards = absorbing_success(torch.tensor([0.5, 0.9]), torch.tensor([False, True]), 0.9)
    torch.testing.assert_close(rewards, torch.tensor([0.5, 0.9 + 9.0]))


def test_an_executor_with_yaw_bins_is_refused_by_the_gaussian_actor():
    with pytest.raises(ValueError, match="self-imitation"):
        ActorCritic(ExecutorPolicy(ExecutorConfig(yaw_bins=5)), len(PRIVILEGED_NAMES))


def test_actor_log_prob_and_bc_penalty():
    torch.manual_seed(1)
    ac = ActorCritic(ExecutorPolicy(ExecutorConfig()), len(PRIVILEGED_NAMES), init_std=0.5)
    feat = ac.features(torch.randint(0, 255, (6, 3, 64, 64, 3), dtype=torch.uint8),
                       torch.randn(6, len(STATE_NAMES)))
    action, logp = ac.sample(feat)
    mean, logit = ac.head(feat)
    by_hand = (-((action[:, :4] - mean) ** 2) / (2 * 0.25) - math.log(0.5)
               - 0.5 * math.log(2 * math.pi)).sum(1)
    by_hand += torch.where(action[:, 4] > 0, torch.nn.functional.logsigmoid(logit),
                           torch.nn.functional.logsigmoid(-logit))
    torch.testing.assert_close(logp, by_hand.detach())
    assert set(ac.env_action(action)[:, 4].tolist()) <= {-1.0, 1.0}
    assert ac.bc_penalty(feat, 0.1).item() == pytest.approx(0.0, abs=1e-9)
    # pushed away from BC, the penalty alone pulls the head back
    with torch.no_grad():
        for p in ac.policy.net.mlp.parameters():
            p.add_(0.05 * torch.randn_like(p))
    before = ac.bc_penalty(feat, 0.1).item()
    moved_mean, moved_logit = ac.head(feat)
    bc_out = ac.bc_head(feat)
    bc_mean, bc_logit = torch.tanh(bc_out[:, :4]), bc_out[:, 4]
    velocity_term = ((moved_mean - bc_mean) ** 2).sum(1).mean()
    grip_term = ((moved_logit - bc_logit) ** 2).mean()
    torch.testing.assert_close(ac.bc_penalty(feat, grip_weight=2.0), velocity_term + 2 * grip_term)
    optimizer = torch.optim.Adam(ac.trainable(), lr=1e-3)
    for _ in range(100):
        optimizer.zero_grad()
        ac.bc_penalty(feat, 0.1).backward()
        optimizer.step()
    assert before > 1e-3 and ac.bc_penalty(feat, 0.1).item() < 0.1 * before
    # the encoder is frozen: only the head, log-std and critic train
    assert all(not p.requires_grad for p in ac.policy.net.blocks.parameters())


def _outputs(path, feat):
    policy = load_policy(path)
    velocity, logit = policy.net.mlp(feat).split([4, 1], dim=1)
    return torch.cat([torch.tanh(velocity), logit], 1).detach()


@pytest.mark.slow
def test_finetune_runs_checkpoints_resumes_and_regulariser_holds_bc(bc_policy, tmp_path,
                                                                     capsys):
    base = dict(policy=str(bc_policy), pairs=("red-on-blue", "green-on-red"), num_envs=1,
                rollout_steps=32, epochs=2, minibatches=2, max_steps=40, eval_every=64,
                eval_episodes=1, critic_warmup=0, init_std=0.5)
    torch.manual_seed(0)
    feat = torch.randn(16, 3 * 8 + len(STATE_NAMES))
    bc_out = _outputs(bc_policy, feat)
    # RL term off: the regulariser keeps the actor exactly at BC (the critic still learns)
    held = finetune(FinetuneConfig(out=str(tmp_path / "held"), steps=64, pg_coef=0.0,
                                   **base), progress=False)
    torch.testing.assert_close(_outputs(held / "last", feat), bc_out)
    # RL term on, no regulariser: the actor moves
    free = finetune(FinetuneConfig(out=str(tmp_path / "free"), steps=64, bc_coef=0.0, **base),
                    progress=False)
    moved = (_outputs(free / "last", feat) - bc_out).abs().max()
    assert moved > 1e-3
    state = json.loads((free / "last" / "train_state.json").read_text())
    assert [h["step"] for h in state["history"]] == [0, 64]
    assert set(state["history"][0]["success"]) == {"red-on-blue", "green-on-red"}
    assert {p.name for p in (free / "best").iterdir()} >= {"config.json", "model.safetensors"}
    # a second run into the same directory needs --resume; resuming continues the count
    with pytest.raises(FileExistsError, match="--resume"):
        finetune(FinetuneConfig(out=str(free), steps=128, **base), progress=False)
    finetune(FinetuneConfig(out=str(free), steps=128, bc_coef=0.0, resume=True, **base),
             progress=False)
    state = json.loads((free / "last" / "train_state.json").read_text())
    assert [h["step"] for h in state["history"]] == [0, 64, 128]
    assert isinstance(load_policy(free / "best"), ExecutorPolicy)
    # resumed once more: complete; with another setting: refused, naming it
    capsys.readouterr()
    finetune(FinetuneConfig(out=str(free), steps=128, bc_coef=0.0, resume=True, **base),
             progress=False)
    assert f"{free} is complete (128 env steps" in capsys.readouterr().out
    with pytest.raises(ValueError, match=r"other settings: bc_coef 0.0 \(now 1.0\)"):
        finetune(FinetuneConfig(out=str(free), steps=128, resume=True, **base), progress=False)


@pytest.mark.parametrize("algo", ["ppo", "self-imitation"])
def test_finetune_cli_rejects_bad_input(bc_policy, tmp_path, capsys, algo):
    assert main(["finetune", "--algo", algo, "--policy", str(tmp_path / "nope"), "--out",
                 str(tmp_path / "run")]) == 2
    assert "not a de-distill checkpoint" in capsys.readouterr().err
    mono = tmp_path / "mono"
    MonolithicPolicy(MonolithicConfig()).save_pretrained(mono)
    assert main(["finetune", "--algo", algo, "--policy", str(mono), "--out",
                 str(tmp_path / "run")]) == 2
    assert "needs a D/E executor" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    with pytest.raises(SystemExit) as exc:
        main(["finetune", "--policy", str(bc_policy), "--out", "x", "--pairs", "red-on-red"])
    assert exc.value.code == 2


def test_wrappers_draw_tasks_and_give_views_and_privileged_state():
    env = make_finetune_env(pairs=("green-on-red", "blue-on-green"), sets=("cubes", "set2"),
                            representation="mask+edge", backend="sim",
                            cameras=("front_left", "front_right", "back_left"), max_steps=20)
    seen = set()
    obs, info = env.reset(seed=5)
    first = (info["pair"], info["object_set"])
    for _ in range(8):
        obs, info = env.reset()
        seen.add((info["pair"], info["object_set"]))
        assert env.observation_space.contains(obs)
        base = env.unwrapped
        assert obs["views"].shape == (3, 64, 64, 3)
        assert set(obs) == {"views", "state", "privileged"}
        # channel 0 is the top object's mask, as the ground-truth segmentation has it
        labels = base.scene.segmentation()["front_left"]
        np.testing.assert_array_equal(obs["views"][0, ..., 0] > 0,
                                      labels == COLOURS.index(base.task.top) + 1)
        tcp = base.scene.tcp_pos()
        top = base.scene.object_vertices(base.task.top).mean(0)
        np.testing.assert_allclose(obs["privileged"][3:6], top - tcp, atol=1e-6)
    assert {p for p, _ in seen} == {"green-on-red", "blue-on-green"}
    assert {s for _, s in seen} == {"cubes", "set2"}
    env.reset(seed=5)
    assert (env.unwrapped.task.name, env.unwrapped.config.object_set) == first
    env.close()


def test_cell_weights_draw_cells_in_proportion():
    env = RandomTask(RGBStackingEnv(image_size=16, cameras=("front_left",)),
                     pairs=("green-on-red", "blue-on-green"), sets=("cubes", "set2"),
                     cell_weights={"cubes/blue-on-green": 3.0, "set2/green-on-red": 1.0})
    _, info = env.reset(seed=3)
    drawn = [(info["object_set"], info["pair"])]
    for _ in range(39):
        _, info = env.reset()
        drawn.append((info["object_set"], info["pair"]))
    assert set(drawn) == {("cubes", "blue-on-green"), ("set2", "green-on-red")}
    assert 22 <= drawn.count(("cubes", "blue-on-green")) <= 38  # 30 expected, sd 2.7
    env.close()
    with pytest.raises(ValueError, match="cell weights"):
        RandomTask(RGBStackingEnv(), pairs=("green-on-red",), sets=("cubes",),
                   cell_weights={"set1/green-on-red": 1.0})
