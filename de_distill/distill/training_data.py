"""The datasets one behaviour-cloning run learns from, and how each batch draws on them.

Several datasets train as their merge would (``de-distill merge``), without writing the
merged copy: they must hold the same views (cameras, image size, representation, backend,
edge method) and the same state and action; the first one's task and teacher stand for all,
their object sets are joined, and the state's normalisation is LeRobot's aggregate of theirs.
Batches draw uniformly over every frame (as from the merge), or each dataset gets a given
share of each batch whatever its size; either way the first steps of every episode can be
drawn more often than the rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from de_distill.datasets.features import ACTION, STATE, camera_key
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.recording import read_metadata
from de_distill.distill.views_settings import views_settings
from de_distill.sim.arena import ALL_CAMERAS


@dataclass
class TrainingData:
    """Opened training datasets and what the student takes from them."""

    datasets: list
    """The ``LeRobotDataset``s, in order."""
    cameras: tuple[str, ...]
    """Cameras the student sees."""
    image_size: int
    """Side of the square views, pixels."""
    settings: dict
    """``ExecutorConfig`` fields set by the data (``views_settings`` of the first)."""
    source: dict
    """The first dataset's recording metadata (its teacher, for DAgger)."""
    sets: tuple[str, ...]
    """Object sets the datasets cover, first seen first."""
    stats: dict
    """Normalisation statistics of the state over every dataset."""
    state_dim: int
    """Components of the datasets' ``observation.state``."""


def _views(dataset) -> tuple:
    """What a student trained on ``dataset`` sees and outputs, as a comparable tuple."""
    features = dataset.meta.features
    cameras = tuple(c for c in ALL_CAMERAS if camera_key(c) in features)
    shapes = tuple((key, tuple(features[key]["shape"]))
                   for key in (*map(camera_key, cameras), STATE, ACTION) if key in features)
    return cameras, shapes


def open_training_data(roots: list[str | Path], arch: str) -> TrainingData:
    """Open ``roots`` for a student of ``arch``; refuses in one line datasets a single
    student cannot train on together."""
    from lerobot.datasets import aggregate_stats

    roots = [Path(r) for r in roots]
    datasets = [open_dataset(r) for r in roots]
    settings = [views_settings(r, arch, f"--arch {arch}") for r in roots]
    views = [_views(ds) for ds in datasets]
    widths = [dict(shapes).get(STATE, (0,))[0] for _, shapes in views]
    for root, got, view, width in zip(roots[1:], settings[1:], views[1:], widths[1:],
                                      strict=True):
        for key in sorted(set(got) - {"trained_task"}):
            if got[key] != settings[0][key]:
                raise ValueError(f"cannot train on {roots[0]} and {root} together: their "
                                 f"{key}s differ ({settings[0][key]!r}, {got[key]!r}); render "
                                 "them alike first")
        if width != widths[0]:
            raise ValueError(f"cannot train on {roots[0]} and {root} together: their "
                             f"observation.state has {widths[0]} and {width} components "
                             f"(a dataset recorded before the wrist load has 8); collect the "
                             "older one again, or train on each alone")
        if view != views[0]:
            raise ValueError(f"cannot train on {roots[0]} and {root} together: their cameras, "
                             f"state or action differ ({views[0]} and {view})")
    sources = [meta.get("source") or meta for meta in map(read_metadata, roots)]
    sets = tuple(dict.fromkeys(s for src in sources for s in src.get("sets", ("cubes",))))
    stats = [{STATE: ds.meta.stats[STATE]} for ds in datasets]
    stats = stats[0] if len(stats) == 1 else aggregate_stats(stats)
    cameras = views[0][0]
    size = int(datasets[0].meta.features[camera_key(cameras[0])]["shape"][0])
    return TrainingData(datasets, cameras, size, settings[0], sources[0], sets, stats,
                        widths[0])


def start_frame_weights(episode_lengths: list[int], frames: int, weight: float) -> torch.Tensor:
    """Each frame's relative weight in a dataset cached episode after episode (as
    ``FrameCache`` lays it out), episodes ``episode_lengths`` long: ``weight`` for the first
    ``frames`` steps of every episode (right after its start), 1 for the rest."""
    if not 0 < weight < float("inf") or frames < 1:
        raise ValueError(f"--start-weight {weight} --start-frames {frames}: the weight must be "
                         "positive (1: no emphasis) and the frames at least 1")
    step = torch.cat([torch.arange(n) for n in episode_lengths]) if episode_lengths else \
        torch.zeros(0, dtype=torch.long)
    return torch.where(step < frames, weight, 1.0).double()


def episode_ends(episode_lengths: list[list[int]]) -> torch.Tensor:
    """Each frame's last frame of its episode, as an index into a frame cache holding the
    datasets one after another, each episode after episode (``episode_lengths``: per dataset,
    its episodes' lengths in order)."""
    lengths = torch.tensor([n for dataset in episode_lengths for n in dataset], dtype=torch.long)
    return torch.repeat_interleave(torch.cumsum(lengths, 0) - 1, lengths)


def episode_starts(episode_lengths: list[list[int]]) -> torch.Tensor:
    """Each frame's first frame of its episode, laid out as for :func:`episode_ends`."""
    lengths = torch.tensor([n for dataset in episode_lengths for n in dataset], dtype=torch.long)
    return torch.repeat_interleave(torch.cumsum(lengths, 0) - lengths, lengths)


def earlier_frames(idx: torch.Tensor, episode_start: torch.Tensor, steps: int) -> torch.Tensor:
    """The frames ``steps`` before ``idx`` in their episodes, or the episodes' first where
    they start later (LeRobot pads observation histories so)."""
    return torch.maximum(idx - steps, episode_start[idx])


class BatchSampler:
    """Frame indices of each training batch from a frame cache whose first frames are the
    datasets' (``lengths`` of them, in order): uniform over every frame the cache holds, or,
    given ``weights``, each dataset drawn with probability in proportion to its weight and a
    frame uniformly within it. ``frame_weights`` (one tensor per dataset, see
    :func:`start_frame_weights`) make some frames of a dataset likelier than others; without
    ``weights`` a dataset's share is then its frames' total weight."""

    def __init__(self, lengths: list[int], weights: tuple[float, ...] = (),
                 frame_weights: list[torch.Tensor] | None = None) -> None:
        if weights and len(weights) != len(lengths):
            raise ValueError(f"--dataset-weights gives {len(weights)} weights for "
                             f"{len(lengths)} datasets; give one per --dataset")
        if any(not 0 < w < float("inf") for w in weights):  # also refuses nan
            raise ValueError(f"--dataset-weights {' '.join(map(str, weights))}: every weight "
                             "must be positive (leave a dataset out instead of weighing it 0)")
        self.lengths = torch.tensor(lengths)
        self.starts = torch.cumsum(self.lengths, 0) - self.lengths
        self.weights = torch.tensor(weights, dtype=torch.float64) if weights else None
        self.frame_p = None
        if frame_weights is not None:
            if [len(w) for w in frame_weights] != list(lengths):
                raise ValueError("frame_weights must give one weight per frame of each dataset")
            shares = self.weights if self.weights is not None else \
                torch.stack([w.sum() for w in frame_weights])
            self.frame_p = torch.cat([share * w / w.sum()
                                      for share, w in zip(shares, frame_weights, strict=True)])

    def __call__(self, frames: int, batch_size: int, generator: torch.Generator) -> torch.Tensor:
        """``batch_size`` indices among the cache's ``frames``."""
        if self.frame_p is not None:
            return torch.multinomial(self.frame_p, batch_size, replacement=True,
                                     generator=generator)
        if self.weights is None:
            return torch.randint(0, frames, (batch_size,), generator=generator)
        which = torch.multinomial(self.weights, batch_size, replacement=True,
                                  generator=generator)
        within = torch.rand(batch_size, generator=generator, dtype=torch.float64)
        return self.starts[which] + (within * self.lengths[which]).long()
