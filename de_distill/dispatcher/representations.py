"""Named executor input representations (the paper's ablation), packed per camera."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from de_distill.dispatcher.filters import mask_filter, pointer_filter

REPRESENTATIONS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], bool]] = {
    "mask+edge": (mask_filter, True),
    "pointer+edge": (pointer_filter, True),
    "mask": (mask_filter, False),
    "pointer": (pointer_filter, False),
}
"""Representation name -> (object filter, whether the edge channel is filled)."""


def check_representation(name: str) -> str:
    if name not in REPRESENTATIONS:
        raise ValueError(f"unknown representation {name!r}; choose from "
                         f"{', '.join(REPRESENTATIONS)}")
    return name


def pack_view(representation: str, masks: np.ndarray, edges: np.ndarray | None) -> np.ndarray:
    """One camera's executor input: uint8 (H, W, 3) = [object 1, object 2, edges].

    ``masks`` is bool (n_objects, H, W) with n_objects <= 2; missing channels are zero.
    """
    object_filter, with_edges = REPRESENTATIONS[check_representation(representation)]
    h, w = masks.shape[1:]
    view = np.zeros((h, w, 3), dtype=np.uint8)
    for k in range(min(len(masks), 2)):
        view[..., k] = object_filter(masks[k])
    if with_edges and edges is not None:
        view[..., 2] = edges
    return view
