"""Episode starts saved to a file: physics states an episode can continue from (the reset
option ``start_state``), with the seed, set, condition and task they belong to."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from de_distill.sim.task import StackTask


@dataclass(frozen=True)
class EpisodeStart:
    """One start: reset with ``seed``, ``object_set``, ``condition`` and ``physics``."""

    seed: int
    """The seed the state's episode was reset with (it fixes the objects' shapes)."""
    object_set: str
    task: str
    """What the episode from here is asked to do, e.g. ``green-on-red``."""
    keep: tuple[str, ...]
    """Stacks (``TOP-on-BOTTOM``) standing at the start that must still stand at the end."""
    physics: np.ndarray
    """The physics state (``observation["physics"]``)."""


def save_starts(path: str | Path, starts: list[EpisodeStart], condition: str) -> Path:
    """Write ``starts`` (all in scene ``condition``) to ``path`` (``.npz``) atomically."""
    if not starts:
        raise ValueError("no starts to save")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    with open(tmp, "wb") as f:
        np.savez_compressed(
            f, physics=np.stack([s.physics for s in starts]),
            seed=np.array([s.seed for s in starts]),
            object_set=np.array([s.object_set for s in starts]),
            task=np.array([s.task for s in starts]),
            keep=np.array([",".join(s.keep) for s in starts]),
            condition=np.array(condition))
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)
    return path


def load_starts(path: str | Path) -> tuple[list[EpisodeStart], str]:
    """The starts in ``path`` and their scene condition; a ValueError for a file that is not
    one :func:`save_starts` wrote."""
    try:
        with np.load(path) as f:
            arrays = {k: f[k] for k in ("physics", "seed", "object_set", "task", "keep",
                                        "condition")}
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"{path} is not a starts file ({err}); write one with "
                         "de-distill handovers") from None
    starts = []
    for i in range(len(arrays["seed"])):
        keep = tuple(k for k in str(arrays["keep"][i]).split(",") if k)
        for stack in keep:
            StackTask.parse(stack)
        starts.append(EpisodeStart(int(arrays["seed"][i]), str(arrays["object_set"][i]),
                                   str(arrays["task"][i]), keep, arrays["physics"][i]))
    return starts, str(arrays["condition"])
