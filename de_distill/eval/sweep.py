"""Success sweeps of policies over object sets and colour pairs (or dispatcher programs).

Every cell (policy, set, pair) runs episodes with seeds ``seed + i`` — the same initial
states for every policy, by default ``EVAL_SEED``+, disjoint from every seed range that
collection and training use (:mod:`de_distill.sim.seeds`) — and is cached atomically under
``out/cells/`` so that an interrupted sweep resumes without recomputing finished cells.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

from tqdm import tqdm

from de_distill.dispatcher.programs import (
    PROGRAM_OBJECTS,
    PROGRAM_STEPS,
    Program,
    check_program,
    check_switch,
    make_program,
)
from de_distill.eval.stats import wilson_interval
from de_distill.parallel import make_pool
from de_distill.sim.env import EnvConfig, RGBStackingEnv, check_condition
from de_distill.sim.objects import check_object_set
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.tasks import parse_task
from de_distill.teachers import make_teacher
from de_distill.teachers.program_rollout import make_program_env, run_program
from de_distill.teachers.rollout import run_episode
from de_distill.teachers.skills import parse_skills


@dataclass
class SweepConfig:
    """What to evaluate and how."""

    policies: tuple[str, ...] = ("scripted",)
    """Teacher specs of the policies under test."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets."""
    pairs: tuple[str, ...] = ("red-on-blue",)
    """Tasks: colour pairs as ``TOP-on-BOTTOM``, lifts as ``lift-OBJECT`` (ignored when
    ``program`` is set)."""
    episodes: int = 10
    """Episodes per cell."""
    seed: int = EVAL_SEED
    """Episode ``i`` of every cell uses seed ``seed + i``."""
    workers: int = 1
    """Processes running cells in parallel."""
    ray: str = ""
    """Ray cluster address (or ``local``): run the ``workers`` as Ray actors instead."""
    condition: str = "none"
    """Scene variation (robustness study)."""
    program: str = ""
    """Dispatcher program (``two-towers``, ``triple-stack``, ``four-stack``) instead of single
    pairs."""
    switch: str = "time"
    """When a program moves to its next call: ``time`` (after ``PROGRAM_STEPS``) or
    ``success`` (on the sub-task's success signal, at the latest after ``PROGRAM_STEPS``)."""
    retries: int = 0
    """Turns a program's dispatcher may add to repeat a call whose stack does not stand when
    the call's turn ends (``dispatcher.programs.ProgramCursor``); 0: the paper's programs."""
    max_steps: int = 0
    """Time limit of an episode (a program's: of each call's turn); 0: the default (the
    environment's for single pairs, ``PROGRAM_STEPS`` a turn for programs)."""
    out: str = ""
    """Directory caching finished cells (empty: no caching)."""

    def validate(self) -> None:
        """Fail on bad input before any process starts."""
        check_condition(self.condition)
        if self.program:
            check_program(self.program)
        check_switch(self.switch)
        if self.retries < 0:
            raise ValueError(f"--retries {self.retries}: give 0 or a positive number of turns")
        if self.retries and not self.program:
            raise ValueError("--retries repeats a program's calls: give --program too")
        if self.max_steps < 0:
            raise ValueError(f"--max-steps {self.max_steps}: give a positive number of steps "
                             "(or 0 for the default)")
        for pair in self.pairs:
            parse_task(pair)
        for name in self.sets:
            check_object_set(name)
        for policy in self.policies:
            make_teacher(policy)

    @property
    def call_steps(self) -> int:
        """Time limit of each call of a program."""
        return self.max_steps or PROGRAM_STEPS

    @property
    def episode_steps(self) -> int:
        """Time limit of a single-pair episode."""
        return self.max_steps or EnvConfig.max_steps

    @property
    def columns(self) -> tuple[str, ...]:
        return (self.program,) if self.program else tuple(parse_task(p).name
                                                          for p in self.pairs)


@dataclass
class CellResult:
    """Aggregated outcome of one (policy, set, pair) cell."""

    policy: str
    object_set: str
    pair: str
    successes: int
    episodes: int
    mean_return: float
    mean_steps: float
    condition: str = "none"
    seed: int = 0
    """Seed of the cell's first episode."""
    weights: str = ""
    """Digest of the policy's files when it was loaded from disk (:func:`weights_digest`)."""
    failures: dict[str, int] = field(default_factory=dict)
    """Failed program episodes by cause (``call K: KIND``, see ``teachers.program_rollout``)."""
    switch: str = ""
    """The program's switch rule ("" for single pairs)."""
    max_steps: int = 0
    """The sweep's time limit (0: the default)."""
    retries: int = 0
    """The program dispatcher's retries (0 for single pairs)."""
    rate: float = field(init=False)
    ci_low: float = field(init=False)
    ci_high: float = field(init=False)

    def __post_init__(self) -> None:
        self.rate = self.successes / self.episodes if self.episodes else 0.0
        self.ci_low, self.ci_high = wilson_interval(self.successes, self.episodes)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> CellResult:
        return cls(**{k: v for k, v in d.items() if k not in ("rate", "ci_low", "ci_high")})


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)[-80:]


def weights_digest(spec: str) -> str:
    """SHA-256 (16 hex digits) of the weight and config files of a policy loaded from a
    directory (``pretrained``, ``checkpoint:PATH``, ``lerobot:PATH``, ...); "" otherwise.
    A cached cell counts only for the files it was measured with: a checkpoint re-trained or
    fine-tuned in place is evaluated again."""
    kind, prefixed, target = spec.partition(":")
    if kind in ("skills", "ensemble"):  # several executors: the digest of all of them
        if kind == "skills":
            members = parse_skills(target).values()
        else:
            from de_distill.distill.ensemble import parse_ensemble

            members = [f"checkpoint:{path}" for path in parse_ensemble(target)[0]]
        parts = [weights_digest(member) for member in members]
        if not any(parts):
            return ""
        return hashlib.sha256("".join(parts).encode()).hexdigest()[:16]
    if spec == "pretrained":
        from de_distill.distill.policy_teacher import PRETRAINED_DIR as root
    else:
        root = Path(target.split("#")[0])
        if not prefixed or not root.is_dir():
            return ""
    digest = hashlib.sha256()
    for path in sorted([*root.glob("*.safetensors"), *root.glob("*.json")]):
        digest.update(path.name.encode())
        digest.update(_resolved_config(root) if path.name == "config.json" else path.read_bytes())
    return digest.hexdigest()[:16]


def _resolved_config(root: Path) -> bytes:
    """A policy's config.json as loaded, defaults filled in: a changed default of a field
    the file lacks changes the policy's behaviour, so it must change the digest too."""
    from lerobot.configs.policies import PreTrainedConfig

    from de_distill.distill import register_policy_types

    register_policy_types()
    try:
        config = PreTrainedConfig.from_pretrained(root)
    except Exception:  # not a LeRobot config: its bytes are all there is
        return (root / "config.json").read_bytes()
    return json.dumps(asdict(config), sort_keys=True, default=str).encode()


def cell_path(out: Path, policy: str, object_set: str, pair: str) -> Path:
    return out / "cells" / f"{_slug(policy)}__{object_set}__{pair}.json"


def cell_program(cfg: SweepConfig) -> Program | None:
    """The program a cell runs, with its objects, or None for single pairs."""
    return make_program(cfg.program, PROGRAM_OBJECTS[cfg.program]) if cfg.program else None


def make_env(cfg: SweepConfig, object_set: str, render_images: bool = True) -> RGBStackingEnv:
    """The environment of a cell (privileged policies need no images)."""
    program = cell_program(cfg)
    if program is not None:
        return make_program_env(program, object_set, cfg.call_steps, condition=cfg.condition,
                                render_images=render_images, retries=cfg.retries)
    return RGBStackingEnv(object_set=object_set, condition=cfg.condition,
                          render_images=render_images, max_steps=cfg.episode_steps)


def run_cell(cfg: SweepConfig, policy_spec: str, object_set: str, pair: str) -> CellResult:
    """All episodes of one cell (runs in a worker process when ``workers > 1``)."""
    import torch

    torch.set_num_threads(1)  # batch-1 inference: more threads only contend with rendering
    env = make_env(cfg, object_set, render_images=policy_spec != "scripted")
    policy = make_teacher(policy_spec)
    policy.bind(env)
    program = cell_program(cfg)
    successes, returns, steps, failures = 0, 0.0, 0, Counter()
    for i in range(cfg.episodes):
        if program is not None:
            r = run_program(env, policy, program, seed=cfg.seed + i, switch=cfg.switch,
                            time_limit=cfg.call_steps, retries=cfg.retries)
            successes += r.success
            steps += r.steps
            failures.update([r.failure] if r.failure else [])
        else:
            r = run_episode(env, policy, seed=cfg.seed + i, task=parse_task(pair))
            successes += r.success
            returns += r.episode_return
            steps += r.steps
    env.close()
    n = cfg.episodes
    return CellResult(policy=policy_spec, object_set=object_set, pair=pair, successes=successes,
                      episodes=n, mean_return=returns / n, mean_steps=steps / n,
                      condition=cfg.condition, seed=cfg.seed,
                      failures=dict(sorted(failures.items())),
                      switch=cfg.switch if program else "", max_steps=cfg.max_steps,
                      retries=cfg.retries)


def _store(out: Path, cell: CellResult) -> None:
    path = cell_path(out, cell.policy, cell.object_set, cell.pair)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    tmp.write_text(json.dumps(cell.to_dict()))
    tmp.replace(path)


def iter_sweep(cfg: SweepConfig) -> Iterator[CellResult]:
    """Yield every cell's result: cached ones first, then as computed cells finish."""
    cfg.validate()
    out = Path(cfg.out) if cfg.out else None
    weights = {policy: weights_digest(policy) for policy in cfg.policies}
    todo = []
    for policy in cfg.policies:
        for object_set in cfg.sets:
            for pair in cfg.columns:
                path = cell_path(out, policy, object_set, pair) if out else None
                if path is not None and path.is_file():
                    cached = CellResult.from_dict(json.loads(path.read_text()))
                    if (cached.episodes, cached.condition, cached.seed, cached.weights,
                            cached.switch, cached.max_steps, cached.retries) == (
                                cfg.episodes, cfg.condition, cfg.seed, weights[policy],
                                cfg.switch if cfg.program else "", cfg.max_steps,
                                cfg.retries):
                        yield cached
                        continue
                todo.append((policy, object_set, pair))

    def finished(cell: CellResult) -> CellResult:
        cell.weights = weights[cell.policy]
        if out:
            _store(out, cell)
        return cell

    if cfg.workers <= 1 and not cfg.ray:
        for args in todo:
            yield finished(run_cell(cfg, *args))
        return
    with make_pool(cfg.workers, cfg.ray) as pool:
        futures = [pool.submit(run_cell, cfg, *args) for args in todo]
        for future in as_completed(futures):
            yield finished(future.result())


def run_sweep(cfg: SweepConfig, progress: bool = True) -> list[CellResult]:
    """All cells, in a stable order, with a progress bar showing the running success rate."""
    cfg.validate()
    results: list[CellResult] = []
    total = len(cfg.policies) * len(cfg.sets) * len(cfg.columns)
    bar = tqdm(total=total, desc="eval", unit="cell", disable=not progress)
    for cell in iter_sweep(cfg):
        results.append(cell)
        done = sum(c.episodes for c in results)
        bar.set_postfix(success=f"{sum(c.successes for c in results) / done:.0%}")
        bar.update()
    bar.close()
    order = {(p, s, c): i for i, (p, s, c) in enumerate(
        (p, s, c) for p in cfg.policies for s in cfg.sets for c in cfg.columns)}
    return sorted(results, key=lambda c: order[(c.policy, c.object_set, c.pair)])
