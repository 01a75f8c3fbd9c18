"""Behaviour cloning of an executor or monolithic student on a LeRobot dataset.

Read top to bottom: decode every frame once into a frame cache (uint8, in memory or on
disk), then loop: sample a batch, shift it a few pixels, step AdamW; every ``eval_every``
steps roll the student out in the simulator (closed loop: validation loss does not predict
success here) and keep the best.
DAgger rounds let the student act while the scripted expert labels the states it visits.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from accelerate import Accelerator
from tqdm import tqdm

from de_distill.datasets.staging import write_npz
from de_distill.distill import ARCHITECTURES
from de_distill.distill.batches import frame_batch
from de_distill.distill.checkpoints import (
    load_optimizer,
    load_trained_weights,
    save_checkpoint,
    trained_weights_extra,
)
from de_distill.distill.choices import ARCHITECTURE_NAMES
from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.dagger import dagger_round
from de_distill.distill.evaluation import evaluate
from de_distill.distill.frame_cache import FrameCache
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.policy_teacher import PRETRAINED_DIR, load_policy
from de_distill.distill.precision import autocast_bf16
from de_distill.distill.training_data import (
    BatchSampler,
    earlier_frames,
    episode_ends,
    episode_starts,
    open_training_data,
    start_frame_weights,
)
from de_distill.distill.weight_average import WeightAverage
from de_distill.locking import writes_output
from de_distill.resume import report_run_complete
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.seeds import dagger_seed
from de_distill.sim.tasks import parse_task


@dataclass
class TrainConfig:
    """Every hyper-parameter of a behaviour-cloning run."""

    dataset: str
    """LeRobot dataset directory (rendered views for ``executor``, RGB for ``monolithic``)."""
    out: str
    """Run directory: ``best/``, ``last/``, ``tb/``, ``train_config.json``."""
    more_datasets: tuple[str, ...] = ()
    """Further datasets trained on with ``dataset`` as their merge would be (the same views,
    state and action; ``dataset``'s task and teacher stand for all), without writing it."""
    dataset_weights: tuple[float, ...] = ()
    """Each dataset's share of every batch, ``dataset`` first (normalised; empty: each frame
    equally likely, as in the merge); not with DAgger, whose frames would have no share."""
    start_frames: int = 20
    """With ``start_weight``: how many of each episode's first steps count as its start."""
    start_weight: float = 1.0
    """Each episode's first ``start_frames`` frames are drawn this many times as often as its
    others (1: every frame alike): what follows a start (a program's switch point, a handover)
    is a small part of the frames and decides whether the tower stands; not with DAgger."""
    arch: str = "executor"
    """``executor`` (dispatcher views) or ``monolithic`` (raw RGB)."""
    steps: int = 3000
    """Optimiser steps."""
    batch_size: int = 256
    """Samples per step."""
    lr: float = 1e-3
    """AdamW learning rate (cosine-decayed to 10%)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    shift: int = 3
    """Random-shift augmentation: each sample moves by up to this many pixels."""
    loss: str = "mse"
    """How the predicted velocities are scored: ``mse`` or ``l1`` (``ExecutorConfig.train_loss``);
    a run from ``init_from`` trains with this one, whatever its checkpoint was trained with."""
    ema_decay: float = 0.0
    """Keep an exponential moving average of the weights with this decay (0: none) and
    evaluate and publish it in ``best/`` and ``last/`` (``distill.weight_average``);
    ``last/extra.safetensors`` keeps the trained weights, from which ``--resume`` goes on."""
    eval_every: int = 1000
    """Steps between closed-loop evaluations (0: only at the end)."""
    final_eval: bool = True
    """Evaluate at the end too (off: ``best/`` holds the final weights, unevaluated)."""
    eval_episodes: int = 10
    """Episodes per evaluation set."""
    eval_sets: tuple[str, ...] = ()
    """Object sets to evaluate on (default: the dataset's)."""
    eval_max_steps: int = 400
    """Episode length of the closed-loop checks (the benchmark's 400; shorter in tests)."""
    backend: str = ""
    """Dispatcher backend the executor uses in the simulator (default: the dataset's)."""
    dagger_rounds: int = 0
    """DAgger rounds after the first ``steps``: student rollouts relabelled by the expert."""
    dagger_episodes: int = 10
    """Student episodes per DAgger round."""
    dagger_steps: int = 1000
    """Optimiser steps after each DAgger round."""
    dagger_max_steps: int = 400
    """Episode length of the DAgger rollouts (the benchmark's 400; shorter in tests)."""
    dagger_stacked: tuple[str, ...] = ()
    """Stacks built into the start of every second DAgger episode, TOP-on-BOTTOM in order (a
    program's switch point, as ``collect --stacked``): the teacher relabels what the student
    does where a program's later call starts, the other episodes keep the single pairs."""
    seed: int = 0
    """Seed of initialisation, sampling and augmentation."""
    threads: int = 0
    """Torch intra-op threads; 0: torch's own default (``OMP_NUM_THREADS`` where it is set,
    else one per core), so that processes sharing the cores can each be given one."""
    mixed_precision: str = "no"
    """``bf16``: run the forward pass under bfloat16 autocast (weights and optimiser stay
    float32), faster on CPUs with AMX-BF16 and slower without (bench/train_speed.py);
    ``no``: float32; ``auto``: ``bf16`` where the CPU has AMX-BF16, else ``no`` (see
    ``distill.precision.autocast_bf16``; ``train_config.json`` records which)."""
    resume: bool = False
    """Continue from ``last/``."""
    init_from: str = ""
    """Start from this checkpoint's weights and normalisation (a ``RUN/best``, or
    ``pretrained`` for the shipped teacher) instead of a fresh network; it must match the
    dataset's cameras, image size and representation, and ``channels``, ``embedding_dim``,
    ``yaw_bins``, ``chunk_size``, ``keypoints`` and ``state_delta`` where they are given (its
    weights fix its size)."""
    channels: tuple[int, ...] | None = None
    """ResNet block widths; ``None``: the network's default (8, 16, 32), or the
    ``init_from`` checkpoint's."""
    embedding_dim: int | None = None
    """Size of each camera's embedding, the only way the views reach the MLP; ``None``: the
    network's default (8), or the ``init_from`` checkpoint's."""
    yaw_bins: int | None = None
    """Wrist-yaw-rate classes the network also fits and acts with (``ExecutorConfig.yaw_bins``);
    ``None``: none (the yaw rate regressed), or the ``init_from`` checkpoint's."""
    chunk_size: int | None = None
    """Actions the executor predicts from each frame and acts with as a temporal ensemble
    (``ExecutorConfig.chunk_size``); ``None``: 1 (no chunking), or the ``init_from``
    checkpoint's."""
    keypoints: int | None = None
    """Learnt keypoints per camera (``ExecutorConfig.keypoints``: a spatial softmax beside
    each camera's embedding); ``None``: none, or the ``init_from`` checkpoint's."""
    state_delta: int | None = None
    """Also give the executor the state's change over this many steps
    (``ExecutorConfig.state_delta``); ``None``: none, or the ``init_from`` checkpoint's."""
    cache: str = "auto"
    """Where decoded frames live while training: ``memory``, ``disk`` (``RUN/frame_cache``,
    read batch by batch; removed when the run finishes) or ``auto`` (memory when they take at
    most half the available RAM)."""
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the run."""


def _initial_policy(path: Path, expected: ExecutorConfig, size: dict) -> ExecutorPolicy:
    """The checkpoint at ``path`` to start from; refused unless it sees what the data holds
    and has the network ``size`` asks for (the given ``channels`` / ``embedding_dim`` /
    ``yaw_bins``)."""
    try:
        policy = load_policy(path)
    except ValueError as err:
        raise ValueError(f"--init-from: {err}") from None
    got = policy.config

    def sees(c: ExecutorConfig) -> str:
        return f"{c.type} on {c.representation} {c.image_size}px views of {', '.join(c.cameras)}"

    if sees(got) != sees(expected):
        raise ValueError(f"--init-from {path} is a {sees(got)}, but the dataset needs a "
                         f"{sees(expected)}; pick a checkpoint trained on such data")
    if got.state_dim > expected.state_dim:
        raise ValueError(f"--init-from {path} reads a {got.state_dim}-component state, the "
                         f"dataset holds {expected.state_dim} (recorded before the wrist load); "
                         "collect the dataset again, or start without --init-from")
    for name, wanted in size.items():
        if getattr(got, name) != wanted:
            flag = "--" + name.replace("_", "-")
            raise ValueError(f"--init-from {path} has {name} {getattr(got, name)}, not the "
                             f"{wanted} {flag} asks for: its weights fix the network's size; "
                             f"leave {flag} out")
    # what the new data says: its task, the segmentation backend it was rendered with
    got.trained_task, got.backend = expected.trained_task, expected.backend
    got.optimizer_lr, got.train_shift = expected.optimizer_lr, expected.train_shift
    got.train_loss = expected.train_loss
    return policy


@writes_output("train", lambda cfg, *_, **__: cfg.out)
def train(cfg: TrainConfig, progress: bool = True) -> Path:
    """Run behaviour cloning; returns the run directory (best policy in ``best/``).

    One function on purpose, as CleanRL writes its loops: set-up, resume, the loop and its
    checkpoints read top to bottom in the order they run.
    """
    from torch.utils.tensorboard import SummaryWriter

    if cfg.arch not in ARCHITECTURE_NAMES:
        raise ValueError(f"unknown --arch {cfg.arch!r}; choose from "
                         f"{', '.join(ARCHITECTURE_NAMES)}")
    bf16 = autocast_bf16(cfg.mixed_precision)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    run = Path(cfg.out)
    if (run / "last").exists() and not cfg.resume:
        raise FileExistsError(f"{run} already has a run; pass --resume or choose a new --out")
    if cfg.resume and (run / "last").exists():
        saved_decay = json.loads((run / "train_config.json").read_text()).get("ema_decay", 0.0)
        if saved_decay != cfg.ema_decay:
            raise ValueError(f"--resume: {run} was trained with --ema-decay {saved_decay}, not "
                             f"{cfg.ema_decay}; resume with --ema-decay {saved_decay}")
    if cfg.dataset_weights and cfg.dagger_rounds:
        raise ValueError("--dataset-weights with --dagger-rounds: DAgger's frames would have "
                         "no share of the batches; drop one of them")
    if cfg.start_weight != 1 and cfg.dagger_rounds:
        raise ValueError("--start-weight with --dagger-rounds: DAgger's frames would have no "
                         "weight; drop one of them")
    data = open_training_data([cfg.dataset, *cfg.more_datasets], cfg.arch)
    episode_lengths = [list(ds.meta.episodes["length"]) for ds in data.datasets]
    frame_weights = None if cfg.start_weight == 1 else [
        start_frame_weights(lengths, cfg.start_frames, cfg.start_weight)
        for lengths in episode_lengths]
    sampler = BatchSampler([int(ds.meta.total_frames) for ds in data.datasets],
                           cfg.dataset_weights, frame_weights)
    settings = dict(data.settings)
    if cfg.backend:
        settings["backend"] = cfg.backend
    task = parse_task(settings["trained_task"])
    if cfg.dagger_stacked:  # one reset checks the stacks against the task and the scene
        RGBStackingEnv(render_images=False).reset(seed=0, options={
            "task": task, "stacked": list(cfg.dagger_stacked)})
    sets = cfg.eval_sets or data.sets
    config_cls, policy_cls = ARCHITECTURES[cfg.arch]
    cameras = data.cameras
    size = {k: v for k, v in (("channels", cfg.channels and tuple(cfg.channels)),
                              ("embedding_dim", cfg.embedding_dim),
                              ("yaw_bins", cfg.yaw_bins),
                              ("chunk_size", cfg.chunk_size),
                              ("keypoints", cfg.keypoints),
                              ("state_delta", cfg.state_delta)) if v is not None}
    policy_cfg = config_cls(cameras=cameras, image_size=data.image_size, optimizer_lr=cfg.lr,
                            train_shift=cfg.shift, train_loss=cfg.loss,
                            state_dim=data.state_dim, **size, **settings)
    torch.manual_seed(cfg.seed)
    if cfg.init_from:
        policy = _initial_policy(PRETRAINED_DIR if cfg.init_from == "pretrained"
                                 else Path(cfg.init_from), policy_cfg, size)
    else:
        policy = policy_cls(policy_cfg, dataset_stats=data.stats)
    # the run records the size it built (a default or the checkpoint's), as resume compares it
    cfg = replace(cfg, channels=tuple(policy.config.channels),
                  embedding_dim=policy.config.embedding_dim, yaw_bins=policy.config.yaw_bins,
                  chunk_size=policy.config.chunk_size, keypoints=policy.config.keypoints,
                  state_delta=policy.config.state_delta)
    if cfg.chunk_size > 1 and cfg.dagger_rounds:
        raise ValueError("--chunk-size with --dagger-rounds: the relabelled frames are single "
                         "states with no next actions; drop one of them")
    if cfg.state_delta and cfg.dagger_rounds:
        raise ValueError("--state-delta with --dagger-rounds: the relabelled frames are single "
                         "states with no earlier ones; drop one of them")
    episode_end = episode_ends(episode_lengths) if cfg.chunk_size > 1 else None
    episode_start = episode_starts(episode_lengths) if cfg.state_delta else None
    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total_steps = cfg.steps + cfg.dagger_rounds * cfg.dagger_steps

    def cosine(s: int) -> float:  # learning-rate factor: 1 -> 0.1 over the run
        return 0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * min(s / total_steps, 1.0)))

    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, cosine)
    step, best, history = 0, -1.0, []
    averaged, average_updates = None, 0  # the weight average, where a resumed run left it
    if cfg.resume and (run / "last").exists():
        policy = load_policy(run / "last")
        if cfg.ema_decay:  # last/ publishes the average; training goes on from its own weights
            averaged = {name: p.detach().clone() for name, p in policy.named_parameters()}
            load_trained_weights(run / "last", policy)
        optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr,
                                      weight_decay=cfg.weight_decay)
        saved = load_optimizer(run / "last", optimizer)
        step, best, history = saved["step"], saved["best"], saved["history"]
        average_updates = saved.get("ema_updates", 0)
        for group in optimizer.param_groups:
            group.setdefault("initial_lr", cfg.lr)
        schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, cosine, last_epoch=step - 1)
        if step >= total_steps:  # a finished run: nothing to do (no frame cache to build)
            report_run_complete(run, "train_config.json", cfg, f"{step} steps")
            return run
    # One process: a no-op. Under `accelerate launch`: data-parallel over processes (each
    # samples its own batches); the main process evaluates, checkpoints and logs.
    accelerator = Accelerator()
    model, optimizer = accelerator.prepare(policy, optimizer)
    average = (WeightAverage(policy, cfg.ema_decay, averaged, average_updates)
               if cfg.ema_decay else None)  # on the device prepare() moved the weights to
    rank, is_main = accelerator.process_index, accelerator.is_main_process
    if is_main:
        run.mkdir(parents=True, exist_ok=True)
        (run / "train_config.json").write_text(json.dumps(
            asdict(cfg) | {"bf16_autocast": bf16}, indent=1))
    cache = FrameCache.build_many(data.datasets, cameras, cfg.cache,
                                  run / "frame_cache" / f"rank{rank}",
                                  progress=progress and is_main)
    if cfg.state_delta and not cfg.init_from and step == 0:  # a new network: the data's spread
        earlier = earlier_frames(torch.arange(len(cache)), episode_start, cfg.state_delta)
        policy.set_state_delta_std((cache.state - cache.state[earlier]).std(0))
    tb = SummaryWriter(run / "tb") if is_main else None
    gen = torch.Generator().manual_seed(cfg.seed + step + 7919 * rank)
    policy.seed_augmentation(cfg.seed + step + 7919 * rank + 1)
    bar = tqdm(total=total_steps, initial=step, desc=f"train {cfg.arch}", unit="step",
               disable=not progress or not is_main)
    start, first_step = time.time(), step

    def averaged_weights():  # the weights a run evaluates and publishes; yields the trained
        return average.applied(policy) if average else contextlib.nullcontext({})

    def checkpoint_and_eval(rollouts: bool = True) -> None:
        if not is_main:
            accelerator.wait_for_everyone()
            return
        with averaged_weights() as trained:
            evaluate_and_save(rollouts, trained)
        accelerator.wait_for_everyone()

    def evaluate_and_save(rollouts: bool, trained: dict[str, torch.Tensor]) -> None:
        nonlocal best
        if rollouts:
            rates = evaluate(policy, sets, task, cfg.eval_episodes, max_steps=cfg.eval_max_steps)
            score = float(np.mean(list(rates.values())))
            history.append({"step": step, "success": rates, "mean": score})
            for name, rate in rates.items():
                tb.add_scalar(f"success/{name}", rate, step)
            bar.set_postfix(success=f"{score:.0%}", best=f"{max(best, score):.0%}")
            if score > best:
                best = score
                save_checkpoint(run / "best", policy)
        elif not history:  # nothing evaluated yet: best/ holds these weights
            save_checkpoint(run / "best", policy)
        averaging = {"ema_updates": average.updates} if average else {}
        save_checkpoint(run / "last", policy, optimizer,
                        {"step": step, "best": best, "history": history,
                         "processes": accelerator.num_processes} | averaging,
                        extra=trained_weights_extra(trained))

    # DAgger rounds are kept on disk (one file per round and process), so a resumed run
    # trains on the same relabelled frames and goes on with the next round.
    def round_file(k: int) -> Path:
        return run / "dagger" / f"round_{k}_rank{rank}.npz"

    dagger_done = 0
    while round_file(dagger_done).is_file():
        with np.load(round_file(dagger_done)) as saved:
            cache.add(saved["images"], saved["state"], saved["action"])
        dagger_done += 1
    policy.train()
    while step < total_steps:
        if step >= cfg.steps + dagger_done * cfg.dagger_steps and dagger_done < cfg.dagger_rounds:
            policy.eval()
            with averaged_weights():
                images, state, action, student_success = dagger_round(
                    policy, data.source.get("teacher", "scripted"), data.sets, task,
                    cfg.dagger_episodes,
                    dagger_seed(dagger_done, rank, accelerator.num_processes),
                    stacked=cfg.dagger_stacked, max_steps=cfg.dagger_max_steps)
            cache.add(images, state, action)
            round_file(dagger_done).parent.mkdir(parents=True, exist_ok=True)
            write_npz(round_file(dagger_done), {"images": images, "state": state,
                                                "action": action}, compress=False)
            if tb:
                tb.add_scalar("dagger/student_success", student_success, step)
                tb.add_scalar("dagger/frames", len(cache), step)
            dagger_done += 1
            policy.train()
        idx = sampler(len(cache), cfg.batch_size, gen)
        batch = {k: v.to(accelerator.device) for k, v in
                 frame_batch(cache, idx, cameras, episode_end, cfg.chunk_size, episode_start,
                             cfg.state_delta).items()}
        # autocast here, not Accelerator(mixed_precision=...): Accelerate's state is
        # process-wide and refuses a second run in the same process with another precision
        with torch.autocast(accelerator.device.type, dtype=torch.bfloat16, enabled=bf16):
            loss, parts = model(batch)
        optimizer.zero_grad(set_to_none=True)
        accelerator.backward(loss)
        optimizer.step()
        schedule.step()
        if average:
            average.update(policy)
        step += 1
        bar.update()
        if tb and step % 50 == 0:
            tb.add_scalar("loss/total", loss.item(), step)
            for name, value in parts.items():
                tb.add_scalar(f"loss/{name}", value, step)
            tb.add_scalar("speed/samples_per_s", (step - first_step) * cfg.batch_size
                          * accelerator.num_processes / (time.time() - start), step)
        periodic = bool(cfg.eval_every) and step % cfg.eval_every == 0
        if periodic or step == total_steps:
            policy.eval()
            checkpoint_and_eval(rollouts=periodic or cfg.final_eval)
            policy.train()
    bar.close()
    cache.remove()  # finished: a resumed run returns before needing it
    with contextlib.suppress(OSError):  # the last process out removes the empty folder
        (run / "frame_cache").rmdir()
    if tb:
        tb.close()
    return run
