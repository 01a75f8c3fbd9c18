"""Grasp axes of a prop: the closing directions of a parallel-jaw gripper that cross its
narrowest horizontal section."""

from __future__ import annotations

import numpy as np

GRASP_ANGLES = np.linspace(-np.pi / 2, np.pi / 2, 180, endpoint=False)
"""Candidate closing directions (rad), one period of the two-finger symmetry."""


def narrowest_axes(vertices: np.ndarray, angles: np.ndarray,
                   tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The prop's width along each closing direction in ``angles`` (m) and which directions
    are locally narrowest within ``tolerance`` (m) of the narrowest (a cube has two)."""
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    proj = vertices[:, :2] @ dirs.T
    widths = proj.max(0) - proj.min(0)
    local_min = (widths <= np.roll(widths, 1)) & (widths <= np.roll(widths, -1))
    return widths, local_min & (widths <= widths[local_min].min() + tolerance)
