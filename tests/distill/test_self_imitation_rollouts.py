import pytest
import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.self_imitation_rollouts import explore, successful_episodes


def test_only_successful_episodes_are_kept():
    episodes = [["a1", "a2"], ["b1"], ["c1", "c2", "c3"]]
    assert successful_episodes(episodes, [True, False, True]) == [["a1", "a2"],
                                                                  ["c1", "c2", "c3"]]
    assert successful_episodes(episodes, [False] * 3) == []
    with pytest.raises(ValueError):
        successful_episodes(episodes, [True])


def test_exploration_noise_and_grip_draws():
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig())
    views = torch.randint(0, 255, (512, 3, 64, 64, 3), dtype=torch.uint8)
    state = torch.randn(512, policy.config.state_dim)
    mean, logit = policy.net(views.permute(0, 1, 4, 2, 3),
                             (state - policy.state_mean) / policy.state_std)
    greedy = explore(policy, views, state, 0.0, torch.Generator().manual_seed(1))
    torch.testing.assert_close(greedy[:, :4], mean.detach())
    noisy = explore(policy, views, state, 0.2, torch.Generator().manual_seed(1))
    # untrained means sit near 0, so clipping to [-1, 1] hardly touches N(0, 0.2^2)
    assert (noisy[:, :4] - mean).std().item() == pytest.approx(0.2, rel=0.1)
    assert set(noisy[:, 4].tolist()) == {-1.0, 1.0}
    closed = (noisy[:, 4] > 0).float().mean().item()
    assert closed == pytest.approx(torch.sigmoid(logit).mean().item(), abs=0.07)
