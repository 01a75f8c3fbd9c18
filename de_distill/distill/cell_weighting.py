"""Which (set, pair) cells self-imitation visits, and how much each kept success weighs.

``inverse-success`` weighting and ``failure`` sampling (``SelfImitationConfig``) both start
from each cell's successes and episodes among the rollouts so far.
"""

from __future__ import annotations

import numpy as np


def cell_counts(cells, episode_cell: np.ndarray,
                episode_success: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Successes and episodes of each of ``cells`` among the rollouts (``episode_cell``,
    ``episode_success``)."""
    visits = np.asarray(episode_cell)[None, :] == np.asarray(cells)[:, None]
    return (visits & episode_success).sum(1), visits.sum(1)


def success_weights(frame_cell: np.ndarray, episode_cell: np.ndarray,
                    episode_success: np.ndarray) -> np.ndarray:
    """``inverse-success`` weights of one round's kept frames, mean 1: 1/p of their cell."""
    if len(frame_cell) == 0:
        return np.zeros(0)
    cells = np.unique(episode_cell)
    successes, episodes = cell_counts(cells, episode_cell, episode_success)
    weights = 1.0 / (successes / episodes)[np.searchsorted(cells, frame_cell)]
    return weights / weights.mean()


def failure_probabilities(cells: list[str], episode_cell: np.ndarray,
                          episode_success: np.ndarray) -> dict[str, float]:
    """``failure`` rollout probabilities: each cell's in proportion to 1 - p, p = (s + 1) /
    (n + 2) its success rate over the rollouts so far (Laplace-smoothed: an unvisited cell
    counts as 1/2, and no cell's probability is 0)."""
    successes, episodes = cell_counts(cells, episode_cell, episode_success)
    failure = 1 - (successes + 1) / (episodes + 2)
    return dict(zip(cells, (failure / failure.sum()).tolist(), strict=True))
