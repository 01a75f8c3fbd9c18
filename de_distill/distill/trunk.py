"""The student network: a three-block ResNet per camera -> 8-D each, + proprio, MLP -> action.

With keypoints, each camera also gives the soft-argmax image coordinates of K learnt feature
maps after the first block (a spatial softmax, as robomimic's visuomotor encoders and Levine et
al.'s): where things are, to a fraction of a cell, beside the embedding of what is there.

One ResNet is shared by the cameras and run on all views as one batch (grouped convolutions
with a weight set per camera were 4x slower on CPU); the embeddings are concatenated in camera
order, so each camera keeps its own slot in the MLP's input. Widths (8, 16, 32) keep the first
block's activations small: (16, 32, 32) trained at a third of the speed.
"""

from __future__ import annotations

import torch
from torch import nn


class _ResBlock(nn.Module):
    """Residual block at constant width, then a strided downsampling convolution."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_in, 3, padding=1)
        self.conv2 = nn.Conv2d(c_in, c_in, 3, padding=1)
        self.down = nn.Conv2d(c_in, c_out, 3, stride=2, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.conv2(torch.relu(self.conv1(torch.relu(x))))
        return torch.relu(self.down(x + y))


class SpatialSoftmax(nn.Module):
    """Feature maps (N, C, H, W) -> the expected image coordinates (N, 2K) in [-1, 1] of K
    maps a 1x1 convolution makes from them, each map a softmax over its cells (x then y)."""

    def __init__(self, c_in: int, keypoints: int) -> None:
        super().__init__()
        self.maps = nn.Conv2d(c_in, keypoints, 1)
        self.log_temperature = nn.Parameter(torch.zeros(()))
        """Learnt softmax temperature (log): sharper maps locate a point more precisely."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        weights = torch.softmax(self.maps(x).flatten(2) / self.log_temperature.exp(), dim=-1)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h, device=x.device),
                                torch.linspace(-1, 1, w, device=x.device), indexing="ij")
        return torch.cat([(weights * xs.reshape(-1)).sum(-1),
                          (weights * ys.reshape(-1)).sum(-1)], dim=1)


def yaw_bin_centres(bins: int) -> torch.Tensor:
    """Centres of ``bins`` evenly spaced wrist-yaw-rate bins over [-1, 1], ends included."""
    return torch.linspace(-1.0, 1.0, bins)


class StudentNet(nn.Module):
    """Images (B, cameras, 3, H, W) (uint8, or float in [0, 1]) and state (B, S) -> (B, 4)
    velocities in [-1, 1] and (B,) grip logits.

    With ``yaw_bins`` > 0 the MLP also scores that many wrist-yaw-rate bins, and the yaw rate
    it acts with is the best-scoring bin's centre: a regressed yaw rate averages a turn the
    views leave uncertain down to a slow one, a classified one commits to a direction.
    With ``chunk`` > 1 it also predicts the next ``chunk - 1`` steps' velocities and grips
    (``chunk_heads``); ``heads`` and ``forward`` give the current step's, so whatever reads
    one action a frame (PPO, self-imitation's rollouts) reads the same.
    With ``keypoints`` K > 0 each camera's part of the MLP's input is its embedding followed
    by the 2K coordinates of a ``SpatialSoftmax`` on the first block's output.
    """

    def __init__(self, cameras: int, image_size: int, state_dim: int, channels: tuple[int, ...],
                 embedding_dim: int, hidden_dim: int, yaw_bins: int = 0, chunk: int = 1,
                 keypoints: int = 0) -> None:
        super().__init__()
        self.cameras = cameras
        self.yaw_bins = yaw_bins
        self.chunk = chunk
        self.channels_last = True
        """Run the convolutions on NHWC activations: the same numbers, ~1.8x faster forward
        and backward on CPU at these small widths (bench/train_speed.py compares)."""
        self.stem = nn.Conv2d(3, channels[0], 3, stride=2, padding=1)
        blocks, c = [], channels[0]
        for c_next in channels:
            blocks.append(_ResBlock(c, c_next))
            c = c_next
        self.blocks = nn.Sequential(*blocks)
        side = image_size // 2 ** (1 + len(channels))
        self.project = nn.Linear(c * side * side, embedding_dim)
        self.keypoints = SpatialSoftmax(channels[0], keypoints) if keypoints else None
        self.mlp = nn.Sequential(
            nn.Linear((embedding_dim + 2 * keypoints) * cameras + state_dim, hidden_dim),
            nn.ReLU(inplace=True),
            nn.Linear(hidden_dim, hidden_dim), nn.ReLU(inplace=True),
            nn.Linear(hidden_dim, 5 * chunk + yaw_bins),
        )
        self.register_buffer("yaw_centres", yaw_bin_centres(yaw_bins), persistent=False)

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """Per-camera embeddings (and keypoints) concatenated: (B, cameras * (embedding_dim
        + 2 * keypoints)) from images (B, cameras, 3, H, W), uint8 or float in [0, 1]. uint8
        images are rearranged before they become float (a quarter of the bytes to move)."""
        b = images.shape[0]
        x = images.flatten(0, 1)
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        x = x.float().div_(255.0) if x.dtype == torch.uint8 else x.float()
        x = self.blocks[0](torch.relu(self.stem(x)))
        points = [] if self.keypoints is None else [self.keypoints(x)]
        x = self.blocks[1:](x)
        return torch.cat([self.project(x.flatten(1)), *points], dim=1).reshape(b, -1)

    def chunk_heads(self, images: torch.Tensor, state: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """What training fits: regressed velocities (B, chunk, 4) in [-1, 1], grip logits
        (B, chunk) and yaw-rate bin scores (B, yaw_bins), empty without bins. The MLP's
        outputs are laid out [velocities, grips, bins], so a chunk of 1 is the layout of
        checkpoints from before chunking."""
        out = self.mlp(torch.cat([self.embed(images), state], dim=1))
        k = self.chunk
        velocity = torch.tanh(out[:, :4 * k]).unflatten(1, (k, 4))
        return velocity, out[:, 4 * k:5 * k], out[:, 5 * k:]

    def heads(self, images: torch.Tensor, state: torch.Tensor
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The current step's part of ``chunk_heads``: velocities (B, 4), grip logits (B,)
        and yaw-rate bin scores (B, yaw_bins)."""
        velocity, grip_logit, yaw_logits = self.chunk_heads(images, state)
        return velocity[:, 0], grip_logit[:, 0], yaw_logits

    def forward(self, images: torch.Tensor,
                state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """What the policy acts with: velocities (B, 4), the yaw rate the best bin's centre
        where there are bins, and grip logits (B,)."""
        velocity, grip_logit, yaw_logits = self.heads(images, state)
        if self.yaw_bins:
            yaw_rate = self.yaw_centres[yaw_logits.argmax(1)]
            velocity = torch.cat([velocity[:, :3], yaw_rate[:, None]], dim=1)
        return velocity, grip_logit
