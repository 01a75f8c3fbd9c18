"""Training-time augmentation of the students' camera inputs."""

from __future__ import annotations

import torch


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
