"""Training batches from a frame cache: the sampled frames, shifted a few pixels."""

from __future__ import annotations

import torch

from de_distill.datasets.features import ACTION, STATE, camera_key
from de_distill.distill.frame_cache import FrameCache


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator) -> torch.Tensor:
    """Shift each sample's views (B, cams, 3, H, W) by up to ``pad`` pixels (zero fill)."""
    if pad <= 0:
        return images
    b, c, ch, h, w = images.shape
    padded = torch.nn.functional.pad(images.reshape(b, c * ch, h, w), (pad,) * 4)
    oy = torch.randint(0, 2 * pad + 1, (b,), generator=generator).tolist()
    ox = torch.randint(0, 2 * pad + 1, (b,), generator=generator).tolist()
    out = torch.empty_like(padded[:, :, :h, :w], memory_format=torch.contiguous_format)
    for i in range(b):  # one slice copy per sample: ~3x faster than a gather on CPU
        out[i] = padded[i, :, oy[i]:oy[i] + h, ox[i]:ox[i] + w]
    return out.reshape(b, c, ch, h, w)


def frame_batch(cache: FrameCache, idx: torch.Tensor, cameras: tuple[str, ...], shift: int,
                gen: torch.Generator | None) -> dict[str, torch.Tensor]:
    """The policy's input batch for the cached frames at ``idx``, randomly shifted."""
    images = random_shift(cache.images(idx), shift, gen)
    batch = {camera_key(c): images[:, k] for k, c in enumerate(cameras)}
    return batch | {STATE: cache.state[idx], ACTION: cache.action[idx]}
