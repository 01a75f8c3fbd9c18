"""Behaviour cloning of an executor or monolithic student on a LeRobot dataset.

Read top to bottom: load every frame into memory (uint8), then loop: sample a batch, shift
it a few pixels, step AdamW; every ``eval_every`` steps roll the student out in the
simulator (closed loop: validation loss does not predict success here) and keep the best.
DAgger rounds let the student act while the scripted expert labels the states it visits.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from accelerate import Accelerator
from tqdm import tqdm

from de_distill.datasets.features import ACTION, STATE, camera_key
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.datasets.recording import read_metadata
from de_distill.datasets.staging import write_npz
from de_distill.distill import ARCHITECTURES
from de_distill.distill.checkpoints import load_optimizer, save_checkpoint
from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.evaluation import evaluate
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.policy_teacher import PRETRAINED_DIR, StudentTeacher, load_policy
from de_distill.locking import writes_output
from de_distill.resume import report_run_complete
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.seeds import dagger_seed
from de_distill.sim.task import StackTask
from de_distill.teachers import make_teacher

MIXED_PRECISION = ("no", "bf16", "auto")
"""Values of ``TrainConfig.mixed_precision``."""


def cpu_has_amx_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether the CPU reports AMX-BF16 (the flags of Linux's ``/proc/cpuinfo``; False where
    there is none)."""
    try:
        return "amx_bf16" in cpuinfo.read_text().split()
    except OSError:
        return False


def autocast_bf16(mixed_precision: str) -> bool:
    """Whether ``mixed_precision`` trains under bfloat16 autocast: ``bf16`` does, ``no`` does
    not, ``auto`` does where the CPU has AMX-BF16 - bench/train_speed.py measured 1.5x
    float32's samples/s on such a CPU and 0.74x on one with AVX-512 alone. Refuses any other
    value."""
    if mixed_precision not in MIXED_PRECISION:
        raise ValueError(f"unknown --mixed-precision {mixed_precision!r}; choose from "
                         f"{', '.join(MIXED_PRECISION)}")
    return mixed_precision == "bf16" or (mixed_precision == "auto" and cpu_has_amx_bf16())


@dataclass
class TrainConfig:
    """Every hyper-parameter of a behaviour-cloning run."""

    dataset: str
    """LeRobot dataset directory (rendered views for ``executor``, RGB for ``monolithic``)."""
    out: str
    """Run directory: ``best/``, ``last/``, ``tb/``, ``train_config.json``."""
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
    eval_every: int = 1000
    """Steps between closed-loop evaluations (0: only at the end)."""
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
    seed: int = 0
    """Seed of initialisation, sampling and augmentation."""
    threads: int = 2
    """Torch intra-op threads."""
    mixed_precision: str = "no"
    """``bf16``: run the forward pass under bfloat16 autocast (weights and optimiser stay
    float32) - ~1.5x the samples/s on CPUs with AMX-BF16, 0.74x on CPUs without
    (bench/train_speed.py); ``no``: float32; ``auto``: ``bf16`` where the CPU has AMX-BF16,
    else ``no`` (see :func:`autocast_bf16`; ``train_config.json`` records which)."""
    resume: bool = False
    """Continue from ``last/``."""
    init_from: str = ""
    """Start from this checkpoint's weights and normalisation (a ``RUN/best``, or
    ``pretrained`` for the shipped teacher) instead of a fresh network; it must match the
    dataset's cameras, image size and representation. Its channel widths replace
    ``channels``."""
    channels: tuple[int, ...] = (8, 16, 32)
    """ResNet block widths."""
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the run."""


class FrameCache:
    """All frames of a dataset in memory: images uint8 (N, cams, 3, H, W), state, action."""

    def __init__(self, dataset, cameras: tuple[str, ...]) -> None:
        images, states, actions = [], [], []
        for ep in range(dataset.num_episodes):
            data = read_episode(dataset, ep)
            images.append(np.stack([data[camera_key(c)] for c in cameras], axis=1))
            states.append(data[STATE])
            actions.append(data[ACTION])
        self.images = torch.from_numpy(np.concatenate(images)).permute(0, 1, 4, 2, 3).contiguous()
        self.state = torch.from_numpy(np.concatenate(states)).float()
        self.action = torch.from_numpy(np.concatenate(actions)).float()

    def add(self, images: np.ndarray, state: np.ndarray, action: np.ndarray) -> None:
        """Append frames (DAgger): images uint8 (n, cams, H, W, 3)."""
        self.images = torch.cat([self.images, torch.from_numpy(images).permute(0, 1, 4, 2, 3)])
        self.state = torch.cat([self.state, torch.from_numpy(state).float()])
        self.action = torch.cat([self.action, torch.from_numpy(action).float()])

    def __len__(self) -> int:
        return len(self.action)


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


def frame_batch(cache: FrameCache, idx: torch.Tensor, cameras, shift: int, gen) -> dict:
    images = random_shift(cache.images[idx], shift, gen)
    batch = {camera_key(c): images[:, k] for k, c in enumerate(cameras)}
    return batch | {STATE: cache.state[idx], ACTION: cache.action[idx]}


def dagger_round(policy: ExecutorPolicy, teacher_spec: str, sets: tuple[str, ...],
                 task: StackTask, episodes: int,
                 seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Let the student act; the teacher labels every state the student visits."""
    images, states, actions, wins = [], [], [], 0
    teacher = make_teacher(teacher_spec)
    for i in range(episodes):
        env = RGBStackingEnv(object_set=sets[i % len(sets)])
        student = StudentTeacher(policy)
        for agent in (student, teacher):
            agent.bind(env)
        obs, _ = env.reset(seed=seed + i, options={"task": task})
        student.reset(task)
        teacher.reset(task)
        for _ in range(env.config.max_steps):
            views = student.inputs(obs)
            images.append(np.stack([views[c] for c in policy.config.cameras]))
            states.append(obs["state"])
            actions.append(np.asarray(teacher.act(obs), dtype=np.float32))
            obs, _, terminated, truncated, info = env.step(student.act(obs))
            if terminated or truncated:
                break
        wins += info["success"]
        env.close()
    return np.stack(images), np.stack(states), np.stack(actions), wins / episodes


def _initial_policy(path: Path, expected: ExecutorConfig) -> ExecutorPolicy:
    """The checkpoint at ``path`` to start from; refused unless it sees what the data holds."""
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
    # what the new data says: its task, the segmentation backend it was rendered with
    got.trained_task, got.backend = expected.trained_task, expected.backend
    got.optimizer_lr = expected.optimizer_lr
    return policy


@writes_output("train", lambda cfg, *_, **__: cfg.out)
def train(cfg: TrainConfig, progress: bool = True) -> Path:
    """Run behaviour cloning; returns the run directory (best policy in ``best/``)."""
    from torch.utils.tensorboard import SummaryWriter

    if cfg.arch not in ARCHITECTURES:
        raise ValueError(f"unknown --arch {cfg.arch!r}; choose from {', '.join(ARCHITECTURES)}")
    bf16 = autocast_bf16(cfg.mixed_precision)
    torch.set_num_threads(cfg.threads)
    run = Path(cfg.out)
    if (run / "last").exists() and not cfg.resume:
        raise FileExistsError(f"{run} already has a run; pass --resume or choose a new --out")
    dataset = open_dataset(cfg.dataset)
    meta = read_metadata(Path(cfg.dataset))
    source = meta.get("source") or meta
    task = StackTask.parse(source.get("task", "stack red on blue"))
    representation = meta.get("representation", "rgb")
    if (cfg.arch == "executor") == (representation == "rgb"):
        needs = "dispatcher views (de-distill render)" if cfg.arch == "executor" else "raw RGB"
        raise ValueError(f"--arch {cfg.arch} needs {needs}; {cfg.dataset} holds "
                         f"{representation!r} images")
    sets = cfg.eval_sets or tuple(source.get("sets", ("cubes",)))
    config_cls, policy_cls = ARCHITECTURES[cfg.arch]
    cameras = tuple(c for c in CAMERA_NAMES if camera_key(c) in dataset.meta.features)
    size = int(dataset.meta.features[camera_key(cameras[0])]["shape"][0])
    policy_cfg = config_cls(cameras=cameras, image_size=size, channels=tuple(cfg.channels),
                            trained_task=task.text, optimizer_lr=cfg.lr,
                            **({"representation": representation,
                                "backend": cfg.backend or meta.get("backend", "sim")}
                               if cfg.arch == "executor" else {}))
    torch.manual_seed(cfg.seed)
    if cfg.init_from:
        policy = _initial_policy(PRETRAINED_DIR if cfg.init_from == "pretrained"
                                 else Path(cfg.init_from), policy_cfg)
    else:
        policy = policy_cls(policy_cfg, dataset_stats=dataset.meta.stats)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total_steps = cfg.steps + cfg.dagger_rounds * cfg.dagger_steps

    def cosine(s: int) -> float:  # learning-rate factor: 1 -> 0.1 over the run
        return 0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * min(s / total_steps, 1.0)))

    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, cosine)
    step, best, history = 0, -1.0, []
    if cfg.resume and (run / "last").exists():
        policy = policy_cls.from_pretrained(run / "last")
        optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr,
                                      weight_decay=cfg.weight_decay)
        saved = load_optimizer(run / "last", optimizer)
        step, best, history = saved["step"], saved["best"], saved["history"]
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
    rank, is_main = accelerator.process_index, accelerator.is_main_process
    if is_main:
        run.mkdir(parents=True, exist_ok=True)
        (run / "train_config.json").write_text(json.dumps(
            asdict(cfg) | {"bf16_autocast": bf16}, indent=1))
    cache = FrameCache(dataset, cameras)
    tb = SummaryWriter(run / "tb") if is_main else None
    gen = torch.Generator().manual_seed(cfg.seed + step + 7919 * rank)
    bar = tqdm(total=total_steps, initial=step, desc=f"train {cfg.arch}", unit="step",
               disable=not progress or not is_main)
    start, first_step = time.time(), step

    def checkpoint_and_eval() -> None:
        nonlocal best
        if not is_main:
            accelerator.wait_for_everyone()
            return
        rates = evaluate(policy, sets, task, cfg.eval_episodes, max_steps=cfg.eval_max_steps)
        score = float(np.mean(list(rates.values())))
        history.append({"step": step, "success": rates, "mean": score})
        for name, rate in rates.items():
            tb.add_scalar(f"success/{name}", rate, step)
        if score > best:
            best = score
            save_checkpoint(run / "best", policy)
        save_checkpoint(run / "last", policy, optimizer,
                        {"step": step, "best": best, "history": history,
                         "processes": accelerator.num_processes})
        bar.set_postfix(success=f"{score:.0%}", best=f"{best:.0%}")
        accelerator.wait_for_everyone()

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
            images, state, action, student_success = dagger_round(
                policy, source.get("teacher", "scripted"), tuple(source.get("sets", sets)), task,
                cfg.dagger_episodes, dagger_seed(dagger_done, rank, accelerator.num_processes))
            cache.add(images, state, action)
            round_file(dagger_done).parent.mkdir(parents=True, exist_ok=True)
            write_npz(round_file(dagger_done), {"images": images, "state": state,
                                                "action": action}, compress=False)
            if tb:
                tb.add_scalar("dagger/student_success", student_success, step)
                tb.add_scalar("dagger/frames", len(cache), step)
            dagger_done += 1
            policy.train()
        idx = torch.randint(0, len(cache), (cfg.batch_size,), generator=gen)
        batch = {k: v.to(accelerator.device)
                 for k, v in frame_batch(cache, idx, cameras, cfg.shift, gen).items()}
        # autocast here, not Accelerator(mixed_precision=...): Accelerate's state is
        # process-wide and refuses a second run in the same process with another precision
        with torch.autocast(accelerator.device.type, dtype=torch.bfloat16, enabled=bf16):
            loss, parts = model(batch)
        optimizer.zero_grad(set_to_none=True)
        accelerator.backward(loss)
        optimizer.step()
        schedule.step()
        step += 1
        bar.update()
        if tb and step % 50 == 0:
            tb.add_scalar("loss/total", loss.item(), step)
            for name, value in parts.items():
                tb.add_scalar(f"loss/{name}", value, step)
            tb.add_scalar("speed/samples_per_s", (step - first_step) * cfg.batch_size
                          * accelerator.num_processes / (time.time() - start), step)
        if (cfg.eval_every and step % cfg.eval_every == 0) or step == total_steps:
            policy.eval()
            checkpoint_and_eval()
            policy.train()
    bar.close()
    if tb:
        tb.close()
    return run
