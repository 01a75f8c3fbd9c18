"""Training batches from a frame cache (the policy shifts them itself in training mode)."""

from __future__ import annotations

import torch

from de_distill.datasets.features import ACTION, STATE, camera_key
from de_distill.distill.frame_cache import FrameCache


def frame_batch(cache: FrameCache, idx: torch.Tensor,
                cameras: tuple[str, ...]) -> dict[str, torch.Tensor]:
    """The policy's input batch for the cached frames at ``idx``."""
    images = cache.images(idx)
    batch = {camera_key(c): images[:, k] for k, c in enumerate(cameras)}
    return batch | {STATE: cache.state[idx], ACTION: cache.action[idx]}
