"""The D/E executor student as a LeRobot ``PreTrainedPolicy``."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.pretrained import PreTrainedPolicy

from de_distill.distill.augmentation import random_shift
from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.trunk import StudentNet


def two_hot(target: torch.Tensor, bins: int) -> torch.Tensor:
    """Soft labels (B, bins) for values in [-1, 1] over evenly spaced bin centres: the two
    nearest centres share the weight, so the labels' mean is the value itself."""
    position = (target.clamp(-1, 1) + 1) / 2 * (bins - 1)
    low = position.floor().long().clamp(max=bins - 2)
    high_weight = (position - low).unsqueeze(1)
    labels = torch.zeros(target.shape[0], bins, device=target.device)
    labels.scatter_(1, low.unsqueeze(1), 1 - high_weight)
    labels.scatter_add_(1, low.unsqueeze(1) + 1, high_weight)
    return labels


def with_grip(velocity: torch.Tensor, close_probability: torch.Tensor,
              generator: torch.Generator | None) -> torch.Tensor:
    """The action (B, 5): velocities and a grip of +1 (close) or -1 (open), drawn from the
    probability with ``generator``, or closed where it exceeds one half without one."""
    if generator is None:
        close = close_probability > 0.5
    else:
        close = torch.rand(close_probability.shape, generator=generator) < close_probability
    return torch.cat([velocity, torch.where(close, 1.0, -1.0).unsqueeze(1)], dim=1)


def _spread(std) -> torch.Tensor:
    """A standard deviation to divide by: float32, flat, at least 1e-3 (a constant feature)."""
    return torch.as_tensor(std, dtype=torch.float32).reshape(-1).clamp_min(1e-3)


class ExecutorPolicy(PreTrainedPolicy):
    """Behaviour-cloned executor: tanh velocities (MSE), an open/close grip (BCE) and, with
    ``yaw_bins``, the wrist yaw rate as a class too (cross-entropy on two-hot labels); with
    ``chunk_size`` K > 1, the same for each of the next K actions.

    Batches follow LeRobot's convention: ``observation.images.<camera>`` float (B, 3, H, W) in
    [0, 1] (uint8 is accepted too), ``observation.state`` (B, S), ``action`` (B, 5), or with
    chunking (B, K, 5) and ``action_is_pad`` (B, K) where the episode ended before.
    State normalisation statistics are buffers, saved in ``model.safetensors``.
    """

    config_class = ExecutorConfig
    name = "de_executor"

    def __init__(self, config: ExecutorConfig, dataset_stats: dict | None = None,
                 dataset_meta=None, **kwargs):
        if dataset_meta is not None and not config.pretrained_path:
            # LeRobot builds a new policy from a dataset (lerobot-train): take its views' settings
            from de_distill.distill.views_settings import adopt_views

            adopt_views(config, dataset_meta.root)
            config.state_dim = int(dataset_meta.features["observation.state"]["shape"][0])
            config.input_features["observation.state"] = PolicyFeature(FeatureType.STATE,
                                                                       (config.state_dim,))
        super().__init__(config)
        state_inputs = config.state_dim * (2 if config.state_delta else 1)
        self.net = StudentNet(len(config.cameras), config.image_size, state_inputs,
                              config.channels, config.embedding_dim, config.hidden_dim,
                              config.yaw_bins, config.chunk_size, config.keypoints)
        self.register_buffer("state_mean", torch.zeros(config.state_dim))
        self.register_buffer("state_std", torch.ones(config.state_dim))
        if config.state_delta:  # only then: older checkpoints hold no such buffer
            self.register_buffer("state_delta_std", torch.ones(config.state_dim))
        self._states: list[torch.Tensor] = []
        """The states of this episode's last ``state_delta`` steps before the current one,
        oldest first (acting with ``state_delta``)."""
        self._grip_generator = torch.Generator().manual_seed(0)
        self._shift_generator = torch.Generator().manual_seed(0)
        self._chunks: list[torch.Tensor] = []
        """The last ``chunk_size`` steps' predicted chunks (B, K, 5: velocities, close
        probability), oldest first: the temporal ensemble of the current step."""
        if dataset_stats and "observation.state" in dataset_stats:
            self.set_state_stats(dataset_stats["observation.state"]["mean"],
                                 dataset_stats["observation.state"]["std"])

    def set_state_stats(self, mean, std) -> None:
        self.state_mean.copy_(torch.as_tensor(mean, dtype=torch.float32).reshape(-1))
        self.state_std.copy_(_spread(std))

    def set_state_delta_std(self, std) -> None:
        """How far the state moves over ``state_delta`` steps in the training data."""
        self.state_delta_std.copy_(_spread(std))

    def read_state(self, state: torch.Tensor) -> torch.Tensor:
        """The leading ``state_dim`` components of ``state`` (..., S): a policy trained on
        fewer components than today's environment gives (before the wrist load) reads those."""
        if state.shape[-1] < self.config.state_dim:
            raise ValueError(f"the {self.name} policy reads a {self.config.state_dim}-component "
                             f"observation.state, got {state.shape[-1]}: give it the state it "
                             "was trained on (de-distill records it in every dataset)")
        return state[..., :self.config.state_dim]

    def normalise_state(self, state: torch.Tensor) -> torch.Tensor:
        """Proprioception as the network sees it: standardised with the dataset's statistics
        (every caller - BC, PPO's actor, self-imitation's exploration - goes through here)."""
        return (self.read_state(state).float() - self.state_mean) / self.state_std

    def _inputs(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        keys = [f"observation.images.{c}" for c in self.config.cameras]
        missing = [key for key in keys + ["observation.state"] if key not in batch]
        if missing:
            raise ValueError(f"the {self.name} policy reads {', '.join(keys)} and "
                             f"observation.state; the batch lacks {', '.join(missing)}")
        images = torch.stack([batch[key] for key in keys], 1)
        size = self.config.image_size
        if tuple(images.shape[-2:]) != (size, size):
            raise ValueError(f"the {self.name} policy reads {size}x{size} images, got "
                             f"{images.shape[-1]}x{images.shape[-2]}: give {size}x{size} "
                             f"frames (e.g. --env.image_size={size})")
        # uint8 images become float in the network, after rearranging
        state = self.read_state(batch["observation.state"])
        if not self.config.state_delta:
            return images, self.normalise_state(state)
        if state.dim() == 2:
            if self.training:
                raise ValueError(f"the {self.name} policy with state_delta "
                                 f"{self.config.state_delta} trains on each frame's state and "
                                 "the one that many steps before, (B, 2, S): de-distill train "
                                 "gives them")
            earlier = self._remember(state)
        else:
            earlier, state = state[:, 0], state[:, -1]
        delta = (state.float() - earlier.float()) / self.state_delta_std
        return images, torch.cat([self.normalise_state(state), delta], 1)

    def _remember(self, state: torch.Tensor) -> torch.Tensor:
        """Acting: the state ``state_delta`` steps before this one (the episode's first while
        there is none), keeping this one; call once a step, as ``predict``."""
        if self._states and self._states[-1].shape[0] != state.shape[0]:
            self._states.clear()  # another batch of environments: a new episode
        earlier = self._states[0] if self._states else state
        self._states = [*self._states, state.clone()][-self.config.state_delta:]
        return earlier

    def seed_augmentation(self, seed: int) -> None:
        """Seed the training-time random shifts (a resumed run re-seeds from its step)."""
        self._shift_generator.manual_seed(seed)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        images, state = self._inputs(batch)
        if self.training:
            images = random_shift(images, self.config.train_shift, self._shift_generator)
        velocity, grip_logit, yaw_logits = self.net.chunk_heads(images, state)
        action = batch["action"].float()
        action = action.unsqueeze(1) if action.dim() == 2 else action
        k = self.config.chunk_size
        if action.shape[1] != k:
            raise ValueError(f"the {self.name} policy predicts {k} action(s) a frame, the batch "
                             f"gives {action.shape[1]}: train it on each frame's next {k} "
                             "actions (de-distill train does; in LeRobot, the config's "
                             "action_delta_indices)")
        pad = batch.get("action_is_pad")
        valid = torch.ones(action.shape[:2], device=action.device) if pad is None \
            else (~pad.bool()).float()
        n = valid.sum()
        error = velocity - action[..., :4]
        error = error.abs() if self.config.train_loss == "l1" else error ** 2
        fit = (error.mean(-1) * valid).sum() / n
        bce = (F.binary_cross_entropy_with_logits(grip_logit, (action[..., 4] > 0).float(),
                                                  reduction="none") * valid).sum() / n
        loss, parts = fit + 0.1 * bce, {self.config.train_loss: fit.item(),
                                        "grip_bce": bce.item()}
        if self.config.yaw_bins:
            labels = two_hot(action[:, 0, 3], self.config.yaw_bins)
            yaw_ce = -(labels * F.log_softmax(yaw_logits, dim=1)).sum(1).mean()
            loss, parts["yaw_ce"] = loss + 0.1 * yaw_ce, yaw_ce.item()
        return loss, parts

    @torch.no_grad()
    def predict(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """What the policy does at this step before the grip is decided: velocities (B, 4)
        and the probability (B,) that the gripper should close. With chunking, the temporal
        ensemble of this and the last ``chunk_size - 1`` steps' chunks, so call it once a
        step (``reset()`` starts an episode)."""
        if self.config.chunk_size == 1:
            velocity, grip_logit = self.net(*self._inputs(batch))
            return velocity, torch.sigmoid(grip_logit)
        velocity, grip_logit, _ = self.net.chunk_heads(*self._inputs(batch))
        chunk = torch.cat([velocity, torch.sigmoid(grip_logit).unsqueeze(-1)], -1)  # (B, K, 5)
        if self._chunks and self._chunks[-1].shape[0] != chunk.shape[0]:
            self._chunks.clear()  # another batch of environments: a new ensemble
        self._chunks = [*self._chunks, chunk][-self.config.chunk_size:]
        n = len(self._chunks)  # chunk j (oldest first) was predicted n - 1 - j steps ago
        # exp(-m i) normalised, as a softmax: no overflow however negative m is
        weights = torch.softmax(-self.config.chunk_decay * torch.arange(n, dtype=torch.float32),
                                0)
        ensemble = sum(w * c[:, n - 1 - j] for j, (w, c) in enumerate(zip(weights, self._chunks,
                                                                           strict=True)))
        return ensemble[:, :-1], ensemble[:, -1]  # the layout of chunk above

    @torch.no_grad()
    def select_action(self, batch: dict, **kwargs) -> torch.Tensor:
        velocity, close_probability = self.predict(batch)
        return with_grip(velocity, close_probability,
                         self._grip_generator if self.config.grip_sampling else None)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict, **kwargs) -> torch.Tensor:
        """The next ``chunk_size`` actions (B, K, 5) from this frame alone, grips thresholded
        (without chunking: ``select_action``'s one)."""
        if self.config.chunk_size == 1:
            return self.select_action(batch).unsqueeze(1)
        velocity, grip_logit, _ = self.net.chunk_heads(*self._inputs(batch))
        return torch.cat([velocity, torch.where(grip_logit > 0, 1.0, -1.0).unsqueeze(-1)], -1)

    def reset(self) -> None:
        """Start an episode: re-seed the grip draws and forget the last chunks and states
        (otherwise stateless between steps)."""
        self._grip_generator.manual_seed(0)
        self._chunks = []
        self._states = []

    def get_optim_params(self):
        return self.parameters()
