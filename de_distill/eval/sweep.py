"""Success sweeps of a policy over object sets and colour pairs."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field

from tqdm import tqdm

from de_distill.eval.rollout import EpisodeResult, run_episode
from de_distill.eval.stats import wilson_interval
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.objects import check_object_set
from de_distill.sim.task import StackTask
from de_distill.teachers import make_teacher


@dataclass
class SweepConfig:
    """What to evaluate and how."""

    policy: str = "scripted"
    """Teacher spec of the policy under test."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets."""
    pairs: tuple[str, ...] = ("red-on-blue",)
    """Colour pairs as ``TOP-on-BOTTOM``."""
    episodes: int = 10
    """Episodes per (set, pair) cell."""
    seed: int = 0
    """Episode ``i`` of every cell uses seed ``seed + i``: the same scenes for every policy."""
    workers: int = 1
    """Processes running cells in parallel."""
    render_images: bool = False
    """Render camera images (needed by image-based policies)."""

    def validate(self) -> None:
        """Fail on bad input before any process starts."""
        for pair in self.pairs:
            StackTask.parse(pair)
        for name in self.sets:
            check_object_set(name)
        make_teacher(self.policy)


@dataclass
class CellResult:
    """Aggregated outcome of one (set, pair) cell."""

    policy: str
    object_set: str
    pair: str
    successes: int
    episodes: int
    mean_return: float
    mean_steps: float
    rate: float = field(init=False)
    ci_low: float = field(init=False)
    ci_high: float = field(init=False)

    def __post_init__(self) -> None:
        self.rate = self.successes / self.episodes if self.episodes else 0.0
        self.ci_low, self.ci_high = wilson_interval(self.successes, self.episodes)

    def to_dict(self) -> dict:
        return asdict(self)


def _run_cell(cfg: SweepConfig, object_set: str, pair: str) -> CellResult:
    env = RGBStackingEnv(object_set=object_set, render_images=cfg.render_images)
    policy = make_teacher(cfg.policy)
    policy.bind(env)
    task = StackTask.parse(pair)
    results: list[EpisodeResult] = [
        run_episode(env, policy, seed=cfg.seed + i, task=task) for i in range(cfg.episodes)
    ]
    env.close()
    n = len(results)
    return CellResult(
        policy=cfg.policy, object_set=object_set, pair=task.name,
        successes=sum(r.success for r in results), episodes=n,
        mean_return=sum(r.episode_return for r in results) / n,
        mean_steps=sum(r.steps for r in results) / n,
    )


def iter_sweep(cfg: SweepConfig) -> Iterator[CellResult]:
    """Yield one result per cell as cells finish (order is not guaranteed with workers)."""
    cells = [(s, p) for s in cfg.sets for p in cfg.pairs]
    cfg.validate()
    if cfg.workers <= 1:
        for s, p in cells:
            yield _run_cell(cfg, s, p)
        return
    with ProcessPoolExecutor(cfg.workers, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(_run_cell, cfg, s, p) for s, p in cells]
        for future in futures:
            yield future.result()


def run_sweep(cfg: SweepConfig, progress: bool = True) -> list[CellResult]:
    """All cells of the sweep, with a progress bar showing the running success rate."""
    cfg.validate()
    results: list[CellResult] = []
    bar = tqdm(total=len(cfg.sets) * len(cfg.pairs), desc=f"eval {cfg.policy}", unit="cell",
               disable=not progress)
    for cell in iter_sweep(cfg):
        results.append(cell)
        done = sum(c.episodes for c in results)
        bar.set_postfix(success=f"{sum(c.successes for c in results) / done:.0%}")
        bar.update()
    bar.close()
    return results
