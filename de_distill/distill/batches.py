"""Training batches from a frame cache (the policy shifts them itself in training mode)."""

from __future__ import annotations

import torch

from de_distill.datasets.features import ACTION, STATE, camera_key
from de_distill.distill.frame_cache import FrameCache
from de_distill.distill.training_data import earlier_frames


def frame_batch(cache: FrameCache, idx: torch.Tensor, cameras: tuple[str, ...],
                episode_end: torch.Tensor | None = None, chunk: int = 1,
                episode_start: torch.Tensor | None = None, state_delta: int = 0
                ) -> dict[str, torch.Tensor]:
    """The policy's input batch for the cached frames at ``idx``; with ``chunk`` > 1 each
    frame's next ``chunk`` actions (B, chunk, 5), LeRobot's ``action_is_pad`` marking those
    past the last frame of its episode (``episode_end``: each frame's, see
    :func:`~de_distill.distill.training_data.episode_ends`), which stand in for them. With
    ``state_delta`` > 0 the state is (B, 2, S): that many frames before within the episode
    (``episode_start``: each frame's first, see ``episode_starts``), then the frame's own."""
    images = cache.images(idx)
    batch = {camera_key(c): images[:, k] for k, c in enumerate(cameras)}
    batch[STATE] = cache.state[idx]
    if state_delta:
        if episode_start is None:
            raise ValueError("the state's earlier frames need each frame's episode start")
        earlier = earlier_frames(idx, episode_start, state_delta)
        batch[STATE] = torch.stack([cache.state[earlier], batch[STATE]], 1)
    if chunk == 1:
        return batch | {ACTION: cache.action[idx]}
    if episode_end is None:
        raise ValueError("chunks of actions need each frame's episode end")
    ahead = idx.unsqueeze(1) + torch.arange(chunk)
    end = episode_end[idx].unsqueeze(1)
    return batch | {ACTION: cache.action[torch.minimum(ahead, end)], "action_is_pad": ahead > end}
