"""The executor as a stochastic actor, a privileged critic, and the BC regulariser.

The behaviour-cloned executor's image encoder is frozen: the dispatcher's views are already a
task-independent input, and RL adapts the controller (its MLP head) on top of the frozen
8-D-per-camera embeddings. The actor's velocities are Gaussian around the head's tanh output
(a learnt, state-independent standard deviation; the environment clips to [-1, 1]) and its
gripper command is Bernoulli(open) with the head's grip logit. A frozen copy of the BC head
is the reference the regulariser pulls towards.
"""

from __future__ import annotations

import copy
import math

import torch
from torch import nn

from de_distill.distill.modeling_executor import ExecutorPolicy


class ActorCritic(nn.Module):
    """Actor (executor head), critic (on privileged state) and the frozen BC reference."""

    def __init__(self, policy: ExecutorPolicy, privileged_dim: int, init_std: float = 0.2,
                 critic_hidden: int = 256) -> None:
        super().__init__()
        if policy.config.yaw_bins:
            raise ValueError(f"PPO's actor is Gaussian around the regressed yaw rate; this "
                             f"executor turns by {policy.config.yaw_bins} yaw-rate classes: "
                             f"fine-tune it with --algo self-imitation")
        self.policy = policy
        # the views' encoder (whatever parts it has) stays as BC left it; the MLP head learns
        self.policy.net.requires_grad_(False)
        self.policy.net.mlp.requires_grad_(True)
        self.bc_head = copy.deepcopy(policy.net.mlp).requires_grad_(False)
        self.log_std = nn.Parameter(torch.full((4,), math.log(init_std)))
        state_dim = policy.config.state_dim
        self.critic = nn.Sequential(
            nn.Linear(privileged_dim + state_dim, critic_hidden), nn.Tanh(),
            nn.Linear(critic_hidden, critic_hidden), nn.Tanh(),
            nn.Linear(critic_hidden, 1),
        )

    @torch.no_grad()
    def features(self, views: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Frozen actor input: camera embeddings and normalised proprio, (B, F).

        ``views``: uint8 (B, cameras, H, W, 3) as the environment gives them.
        """
        return torch.cat([self.policy.net.embed(views.permute(0, 1, 4, 2, 3)),
                          self.policy.normalise_state(state)], dim=1)

    @staticmethod
    def _split(out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.tanh(out[:, :4]), out[:, 4]

    def head(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Velocity means (B, 4) in [-1, 1] and grip logits (B,)."""
        return self._split(self.policy.net.mlp(features))

    def log_prob_entropy(self, features: torch.Tensor,
                         action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Log-probability (B,) of ``action`` [v(4), grip in {0, 1}] and the entropy (B,)."""
        mean, logit = self.head(features)
        velocity = torch.distributions.Normal(mean, self.log_std.exp())
        grip = torch.distributions.Bernoulli(logits=logit)
        log_prob = velocity.log_prob(action[:, :4]).sum(1) + grip.log_prob(action[:, 4])
        return log_prob, velocity.entropy().sum(1) + grip.entropy()

    @torch.no_grad()
    def sample(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Sampled actions [v(4), grip in {0, 1}] (B, 5) and their log-probabilities (B,)."""
        mean, logit = self.head(features)
        velocity = mean + self.log_std.exp() * torch.randn_like(mean)
        action = torch.cat([velocity, torch.bernoulli(torch.sigmoid(logit))[:, None]], 1)
        return action, self.log_prob_entropy(features, action)[0]

    @staticmethod
    def env_action(action: torch.Tensor) -> torch.Tensor:
        """The environment's action: velocities clipped to [-1, 1], grip {0, 1} -> {-1, +1}."""
        return torch.cat([action[:, :4].clamp(-1, 1), action[:, 4:] * 2 - 1], dim=1)

    def bc_penalty(self, features: torch.Tensor, grip_weight: float) -> torch.Tensor:
        """Mean distance to the BC policy (scalar): squared velocity-mean error plus
        ``grip_weight`` times the squared grip-logit difference. Both are exactly zero,
        gradients included, at the BC policy, so with no RL signal the actor does not drift
        (a KL's rounding noise would, through Adam's normalised steps)."""
        mean, logit = self.head(features)
        bc_mean, bc_logit = self._split(self.bc_head(features))
        return (((mean - bc_mean) ** 2).sum(1).mean()
                + grip_weight * ((logit - bc_logit) ** 2).mean())

    def value(self, privileged: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """State value (B,) from the privileged state and proprio."""
        state = self.policy.read_state(state).float()
        return self.critic(torch.cat([privileged, state], dim=1)).squeeze(1)

    def trainable(self) -> list[nn.Parameter]:
        return [p for p in self.parameters() if p.requires_grad]

    def rl_state(self) -> dict[str, torch.Tensor]:
        """What a resume needs beyond the policy: log_std, critic and the BC reference."""
        return {k: v for k, v in self.state_dict().items() if not k.startswith("policy.")}
