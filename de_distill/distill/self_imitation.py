"""RL fine-tuning by success-filtered self-imitation (reward-weighted regression, 0/1 return).

Read top to bottom: every hyper-parameter lives in :class:`SelfImitationConfig`. Each round
rolls the executor out in ``num_envs`` processes over random colour pairs and object sets
(the fine-tuning environments of :mod:`rl_env`; uniformly, or with ``cell_sampling=failure``
where it has failed most), its velocities perturbed by Gaussian noise
and its grip drawn from its own probability; keeps the episodes that succeeded; and
behaviour-clones the *whole* network (encoder included) on the BC datasets plus every success
kept so far. With the episode's success as its return, reward-weighted regression's M-step
(Peters & Schaal, 2007) is exactly maximum likelihood on the successful samples; the BC
frames stay in the data as the anchor that keeps the policy near what it learnt. After each
round the policy is evaluated on every pair and set; ``best/`` and ``last/`` are kept as in
behaviour cloning. The rollouts and what is kept of them live in :mod:`self_imitation_rollouts`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from de_distill.datasets.staging import write_npz
from de_distill.dispatcher.programs import check_program
from de_distill.distill.batches import frame_batch
from de_distill.distill.cell_weighting import failure_probabilities, success_weights
from de_distill.distill.checkpoints import load_optimizer, load_run_executor, save_checkpoint
from de_distill.distill.choices import CELL_SAMPLINGS, CELL_WEIGHTINGS, RELABELS
from de_distill.distill.evaluation import evaluate_pairs, evaluate_programs, mean_success
from de_distill.distill.frame_cache import FrameCache
from de_distill.distill.precision import autocast_bf16
from de_distill.distill.rl_env import cell_key
from de_distill.distill.self_imitation_rollouts import rollout_round, rollout_summary
from de_distill.distill.training_data import open_training_data
from de_distill.locking import writes_output
from de_distill.resume import report_run_complete
from de_distill.sim.seeds import self_imitation_seed
from de_distill.sim.task import ALL_PAIRS


@dataclass
class SelfImitationConfig:
    """Everything a self-imitation run needs (saved as ``RUN/self_imitation_config.json``)."""

    policy: str
    """Behaviour-cloned executor checkpoint (``RUN/best`` or ``RUN/last``)."""
    out: str
    """Run directory: ``best/``, ``last/``, ``rounds/round_K.npz`` (the successes), ``tb/``."""
    dataset: tuple[str, ...] = ()
    """The BC datasets (rendered views) kept as the anchor, several as their merge would be;
    default: the ones ``policy``'s run trained on (its ``train_config.json``: ``dataset``
    and ``more_datasets``)."""
    pairs: tuple[str, ...] = tuple(p.name for p in ALL_PAIRS)
    """Colour pairs drawn per episode (``TOP-on-BOTTOM``)."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets drawn per episode."""
    rounds: int = 3
    """Rounds of rollouts then training."""
    episodes: int = 240
    """Episodes rolled out per round (all environments together)."""
    noise: float = 0.1
    """Standard deviation of the Gaussian noise on the velocities while rolling out (the
    exploration whose successes are imitated; 0 imitates the policy's own means)."""
    steps: int = 1000
    """Optimiser steps after each round."""
    batch_size: int = 256
    """Samples per step, drawn from the BC frames and the successes (see ``cell_weighting``)."""
    cell_weighting: str = "uniform"
    """``uniform``: every frame equally likely; ``inverse-success``: a success's frames weigh
    1/p, p its (set, pair) cell's success rate in its round, scaled so that the successes
    together weigh as much as under ``uniform`` - RWR's step for the mean *log* success over
    cells, which puts the cells that fail most first."""
    cell_sampling: str = "uniform"
    """Which (set, pair) cells the rollouts visit: ``uniform``, or ``failure`` - after the
    first round, each cell in proportion to its failure rate so far (see
    ``cell_weighting.failure_probabilities``), so that the rollouts go where successes are
    missing."""
    lr: float = 1e-4
    """AdamW learning rate (constant)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    shift: int = 3
    """Random-shift augmentation, as in behaviour cloning."""
    num_envs: int = 2
    """Environment processes (one per core)."""
    max_steps: int = 400
    """Episode length, of rollouts and closed-loop checks alike (a program's: per call)."""
    programs: tuple[str, ...] = ()
    """Dispatcher programs (``triple-stack``, ``two-towers``, ``four-stack``) that a
    ``program_fraction`` share of the rollouts run, over the scene's objects in a random
    order; each call's frames are kept if it succeeded with the earlier stacks standing. The
    in-run checks then score the programs too."""
    program_fraction: float = 0.5
    """Share of the rollouts that are programs when ``programs`` are given (the rest are
    single pairs, which keep what the policy already does)."""
    switch_starts: float = 0.0
    """Share of the program rollouts that start at a later call's switch point, the earlier
    calls' stacks built into the initial state and the hand where the seed put it (the
    situations programs reach, met more often than the executor reaches them itself)."""
    relabel: str = ""
    """``""``: imitate the executor's own actions in the calls that succeeded (the hindsight
    route: no expert); ``scripted``: the privileged route, DAgger - every frame the executor
    visits is kept, labelled with the scripted expert's action for that state."""
    eval_episodes: int = 2
    """Episodes per pair and evaluation set after each round (``FINETUNE_SELECTION_SEED``+)."""
    eval_sets: tuple[str, ...] = ()
    """Sets to evaluate on (default: ``sets``)."""
    mixed_precision: str = "auto"
    """``bf16`` autocast for the training steps (see ``TrainConfig``), or ``no``."""
    threads: int = 0
    """Torch intra-op threads while training (rollouts use one); 0: torch's own default
    (``OMP_NUM_THREADS`` where it is set, else one per core)."""
    cache: str = "auto"
    """Where the BC frames and the kept successes live: ``memory``, ``disk``
    (``RUN/frame_cache``, removed when the run finishes) or ``auto`` (see ``TrainConfig``)."""
    seed: int = 0
    """Seed of the noise, grip draws, sampling and augmentation."""
    resume: bool = False
    """Continue from ``RUN/last`` (a round collected but not trained on is reused)."""
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the run."""


def _anchor_datasets(cfg: SelfImitationConfig) -> list[str]:
    if cfg.dataset:
        return list(cfg.dataset)
    config = Path(cfg.policy).parent / "train_config.json"
    if not config.is_file():
        raise ValueError(f"no --dataset given and {config} is missing; pass the BC datasets "
                         "the policy was trained on as --dataset")
    trained = json.loads(config.read_text())
    return [trained["dataset"], *trained.get("more_datasets", ())]


@writes_output("finetune", lambda cfg, *_, **__: cfg.out)
def self_imitate(cfg: SelfImitationConfig, progress: bool = True) -> Path:
    """Fine-tune ``cfg.policy`` by self-imitation; returns the run directory (``best/``).

    One function on purpose, as CleanRL writes its loops: set-up, resume, the loop and its
    checkpoints read top to bottom in the order they run.
    """
    from torch.utils.tensorboard import SummaryWriter

    if cfg.noise < 0:
        raise ValueError(f"--noise {cfg.noise} is negative; give a standard deviation >= 0")
    for name in cfg.programs:
        check_program(name)
    if cfg.relabel not in RELABELS:
        raise ValueError(f"unknown --relabel {cfg.relabel!r}; choose from scripted (or leave "
                         "it out: the executor's own successful actions)")
    if cfg.relabel and cfg.cell_weighting != "uniform":
        raise ValueError("--relabel scripted keeps failed calls too: use --cell-weighting "
                         "uniform")
    if cfg.cell_weighting not in CELL_WEIGHTINGS:
        raise ValueError(f"unknown --cell-weighting {cfg.cell_weighting!r}; choose from "
                         f"{', '.join(CELL_WEIGHTINGS)}")
    if cfg.cell_sampling not in CELL_SAMPLINGS:
        raise ValueError(f"unknown --cell-sampling {cfg.cell_sampling!r}; choose from "
                         f"{', '.join(CELL_SAMPLINGS)}")
    bf16 = autocast_bf16(cfg.mixed_precision)
    run = Path(cfg.out)
    policy = load_run_executor(cfg.policy, run, cfg.resume)
    anchors = _anchor_datasets(cfg)
    data = open_training_data(
        anchors, "monolithic" if policy.config.representation == "rgb" else "executor")
    cameras = policy.config.cameras
    missing = [c for c in cameras if c not in data.cameras]
    if missing:
        raise ValueError(f"the BC dataset has no {', '.join(missing)} views the policy needs; "
                         "pass the datasets it was trained on as --dataset")
    torch.manual_seed(cfg.seed)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    done, best, history, rollout = 0, -1.0, [], {}
    if cfg.resume:
        saved = load_optimizer(run / "last", optimizer)
        done, best, history = saved["round"], saved["best"], saved["history"]
        if done >= cfg.rounds:
            report_run_complete(run, "self_imitation_config.json", cfg, f"{done} rounds")
            return run
    run.mkdir(parents=True, exist_ok=True)
    (run / "self_imitation_config.json").write_text(json.dumps(
        asdict(cfg) | {"anchor_datasets": anchors, "bf16_autocast": bf16}, indent=1))
    tb = SummaryWriter(run / "tb")
    sets = cfg.eval_sets or cfg.sets

    def evaluate_and_checkpoint() -> None:
        nonlocal best
        policy.eval()
        rates = evaluate_pairs(policy, cfg.pairs, sets, cfg.eval_episodes,
                               max_steps=cfg.max_steps)
        rates |= evaluate_programs(policy, cfg.programs, sets, cfg.eval_episodes,
                                   call_steps=cfg.max_steps)
        score = mean_success(rates)
        history.append({"round": done, "success": rates, "mean": score} | rollout)
        tb.add_scalar("eval/success", score, done)
        if score > best:
            best = score
            save_checkpoint(run / "best", policy)
        save_checkpoint(run / "last", policy, optimizer,
                        {"round": done, "best": best, "history": history})

    def round_file(k: int) -> Path:
        return run / "rounds" / f"round_{k}.npz"

    cache = FrameCache.build_many(data.datasets, cameras, cfg.cache, run / "frame_cache",
                                  progress)
    anchor_frames = len(cache)
    weights = [np.ones(anchor_frames)]  # inverse-success: sampling weight of each cached frame
    episode_cell, episode_success = [], []  # every rollout so far, for cell_sampling=failure
    cells = [cell_key(s, p) for s in cfg.sets for p in cfg.pairs]

    def add(kept: dict[str, np.ndarray]) -> None:
        cache.add(kept["images"], kept["state"], kept["action"])
        if cfg.cell_weighting == "inverse-success":  # never with relabel: its cells may be 0/n
            weights.append(success_weights(kept["cell"], kept["episode_cell"],
                                           kept["episode_success"]))
        episode_cell.append(kept["episode_cell"])
        episode_success.append(kept["episode_success"])

    for k in range(done):
        with np.load(round_file(k)) as kept:
            add(dict(kept))
    gen = torch.Generator().manual_seed(cfg.seed + 7919 * done)
    policy.config.train_shift = cfg.shift
    policy.seed_augmentation(cfg.seed + 7919 * done + 1)
    try:
        if done == 0 and not cfg.resume:  # the BC policy's own score: best/ never falls below
            evaluate_and_checkpoint()
        while done < cfg.rounds:
            visit = (failure_probabilities(cells, np.concatenate(episode_cell),
                                           np.concatenate(episode_success))
                     if cfg.cell_sampling == "failure" and episode_cell else None)
            if round_file(done).is_file():  # collected before an interruption
                with np.load(round_file(done)) as saved_round:
                    kept = dict(saved_round)
            else:
                policy.eval()
                kept = rollout_round(policy, cfg, self_imitation_seed(done), gen, progress,
                                     visit)
                round_file(done).parent.mkdir(parents=True, exist_ok=True)
                write_npz(round_file(done), kept, compress=False)
            rollout = rollout_summary(kept) | ({"rollout_cell_probabilities": visit}
                                               if visit else {})
            tb.add_scalar("rollout/success", kept["episode_success"].mean(), done)
            add(kept)
            tb.add_scalar("rollout/kept_frames", len(cache) - anchor_frames, done)
            policy.train()
            sampling = (torch.from_numpy(np.concatenate(weights))
                        if cfg.cell_weighting == "inverse-success" else None)
            for _ in tqdm(range(cfg.steps), desc=f"round {done + 1}/{cfg.rounds}", unit="step",
                          disable=not progress):
                idx = (torch.randint(0, len(cache), (cfg.batch_size,), generator=gen)
                       if sampling is None else
                       torch.multinomial(sampling, cfg.batch_size, replacement=True,
                                         generator=gen))
                batch = frame_batch(cache, idx, cameras)
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    loss, parts = policy(batch)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
            tb.add_scalar("loss/total", loss.item(), done + 1)
            for name, value in parts.items():
                tb.add_scalar(f"loss/{name}", value, done + 1)
            done += 1
            evaluate_and_checkpoint()
    finally:
        tb.close()
        cache.close()
    cache.remove()
    return run
