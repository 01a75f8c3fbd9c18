"""``de-distill collect``: roll a teacher out and record its episodes as a LeRobot dataset."""

from __future__ import annotations

import json
import shutil
import sys
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from de_distill.datasets.features import (
    ACTION,
    DONE,
    PHYSICS,
    REWARD,
    STATE,
    SUCCESS,
    camera_key,
    recording_features,
)
from de_distill.datasets.recording import DatasetWriter, is_dataset, read_metadata
from de_distill.datasets.staging import EpisodeMeta, Staging
from de_distill.locking import writes_output
from de_distill.parallel import make_pool
from de_distill.resume import report_complete
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import STATE_NAMES, RGBStackingEnv
from de_distill.sim.objects import check_object_set
from de_distill.sim.seeds import COLLECT_SEED
from de_distill.sim.starts import EpisodeStart, load_starts
from de_distill.sim.task import StackTask, is_stacked
from de_distill.sim.tasks import parse_task
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import act_checked


@dataclass
class CollectConfig:
    """Everything ``collect`` needs; saved beside staged episodes so a resume matches."""

    out: str
    """Output dataset directory."""
    teacher: str = "scripted"
    """Teacher spec (``scripted``, ``pretrained``, ``lerobot:PATH``, ``plugin:mod:fn``)."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets; attempt ``a`` uses ``sets[a % len(sets)]``."""
    task: str = "stack red on blue"
    """Task the teacher is asked to do."""
    stacked: tuple[str, ...] = ()
    """Stacks built into every episode's initial state, ``TOP-on-BOTTOM`` in order: a
    program's switch point (``stacked=("red-on-blue",)`` with task ``green-on-red`` is the
    second call of a triple stack)."""
    released: bool = False
    """With ``stacked``: the hand starts open just above the last stack's top object, where a
    program call that switched on success leaves it (otherwise where the seed puts it)."""
    toppled: bool = False
    """With ``stacked``: the last stack's top is then tipped off its bottom and lies beside it
    (``--stacked red-on-blue --task red-on-blue --toppled``: a call repeated by a dispatcher
    with retries, after its placement fell)."""
    starts: str = ""
    """A starts file (``de-distill handovers``): attempt ``a`` continues from its entry ``a``
    (physics state, seed, set, condition and task from the file; ``sets``, ``task``, ``seed``
    and ``condition`` are not used), and succeeds only if the entry's earlier stacks still
    stand at the end."""
    condition: str = "none"
    """Scene variation (``four-objects`` adds the magenta cube that two towers use)."""
    episodes: int = 10
    """Episodes to keep."""
    seed: int = COLLECT_SEED
    """Attempt ``a`` uses seed ``seed + a``."""
    successful_only: bool = False
    """Keep only successful episodes (attempts continue until ``episodes`` are kept)."""
    action_noise: float = 0.0
    """Standard deviation of Gaussian noise added to the teacher's velocities (not its grip)
    before the environment steps them, while the dataset records the teacher's own action
    (DART, Laskey et al. 2017): the episodes then visit states beside the teacher's path,
    labelled with how it would correct them. 0: the teacher's actions as they are."""
    use_videos: bool = True
    """Store cameras as video (``False``: lossless PNG images)."""
    vcodec: str = "h264"
    """Video codec (``h264`` or ``libsvtav1``)."""
    image_size: int = 64
    """Camera resolution."""
    workers: int = 1
    """Rollout processes (the dataset is written by the main process meanwhile)."""
    ray: str = ""
    """Ray cluster address (or ``local``): run the ``workers`` as Ray actors instead."""
    repo_id: str = ""
    """LeRobot repo id stored in the dataset (default ``local/<out name>``)."""
    max_attempts: int = 0
    """Give up after this many attempts (0: ``10 * episodes``)."""
    resume: bool = False
    """Continue an interrupted collection staged beside ``out``."""
    extra: dict = field(default_factory=dict)
    """Free-form notes copied into the dataset metadata."""

    def validate(self) -> None:
        if self.episodes < 1:
            raise ValueError("--episodes must be at least 1")
        if not 0 <= self.action_noise <= 1:
            raise ValueError(f"--action-noise must be between 0 and 1 (a share of the full "
                             f"speed), got {self.action_noise}")
        if self.starts and (self.stacked or self.released or self.toppled):
            raise ValueError("--starts continues from recorded states: give it without "
                             "--stacked, --released or --toppled")
        for s in self.sets:
            check_object_set(s)
        # One reset checks the task, the condition, the stacks (or the first start) and that
        # the scene holds their objects.
        attempt = _attempt(self, 0)
        RGBStackingEnv(object_set=attempt.object_set, render_images=False,
                       condition=attempt.condition).reset(seed=attempt.seed,
                                                          options=attempt.options)
        make_teacher(self.teacher)  # unknown specs fail before any process starts

    def scene_condition(self) -> str:
        """The condition every episode runs in (a starts file's own, with ``starts``)."""
        return _load_starts(self.starts)[1] if self.starts else self.condition

    def attempts(self) -> int:
        """How many attempts there may be (0: no bound but ``max_attempts``)."""
        return len(_load_starts(self.starts)[0]) if self.starts else 0


@dataclass(frozen=True)
class _Attempt:
    """How one attempt starts, and the stacks that must stand at its end."""

    object_set: str
    condition: str
    seed: int
    options: dict
    keep: tuple[str, ...] = ()


_STARTS: dict[str, tuple[list[EpisodeStart], str]] = {}


def _load_starts(path: str) -> tuple[list[EpisodeStart], str]:
    if path not in _STARTS:
        _STARTS[path] = load_starts(path)
    return _STARTS[path]


def _attempt(cfg: CollectConfig, attempt: int) -> _Attempt:
    """Attempt ``attempt``'s set, condition, seed and reset options (the task and the stacks
    built into its start, or the recorded state it continues from)."""
    if cfg.starts:
        starts, condition = _load_starts(cfg.starts)
        start = starts[attempt]
        return _Attempt(start.object_set, condition, start.seed,
                        {"task": parse_task(start.task), "start_state": start.physics},
                        start.keep)
    return _Attempt(cfg.sets[attempt % len(cfg.sets)], cfg.condition, cfg.seed + attempt,
                    {"task": parse_task(cfg.task), "stacked": list(cfg.stacked),
                     "released": cfg.released, "toppled": cfg.toppled})


FINISHED_SETTINGS = ("teacher", "sets", "task", "stacked", "released", "toppled", "starts",
                     "condition", "episodes", "seed", "successful_only", "action_noise")
"""What a finished dataset must have been collected with for ``--resume`` to accept it."""

NOISE_STREAM = 0xDA27
"""Mixed into an attempt's seed for its ``action_noise`` draws (apart from the scene's)."""

_WORKER_ENVS: dict[tuple, RGBStackingEnv] = {}

_WORKER_TEACHERS: dict[str, object] = {}


def rollout_attempt(cfg: CollectConfig, attempt: int) -> tuple[EpisodeMeta, dict | None]:
    """Roll out one attempt in a worker: its metadata, and its frames if they are kept."""
    start = _attempt(cfg, attempt)
    object_set = start.object_set
    key = (object_set, cfg.image_size, start.condition)
    env = _WORKER_ENVS.get(key)
    if env is None:
        env = _WORKER_ENVS[key] = RGBStackingEnv(object_set=object_set, image_size=cfg.image_size,
                                                 condition=start.condition)
    teacher = _WORKER_TEACHERS.get(cfg.teacher)
    if teacher is None:
        teacher = _WORKER_TEACHERS[cfg.teacher] = make_teacher(cfg.teacher)
        if "torch" in sys.modules:  # a policy teacher: batch-1 inference, more threads contend
            sys.modules["torch"].set_num_threads(1)
    teacher.bind(env)
    task, seed = start.options["task"], start.seed
    obs, info = env.reset(seed=seed, options=start.options)
    teacher.reset(task)
    noise = np.random.default_rng([seed, NOISE_STREAM])
    rows: dict[str, list] = {k: [] for k in (STATE, PHYSICS, ACTION, REWARD, SUCCESS, DONE)}
    rows.update({camera_key(c): [] for c in CAMERA_NAMES})
    for step in range(env.config.max_steps):
        action = act_checked(teacher, obs, step)
        for c in CAMERA_NAMES:
            rows[camera_key(c)].append(obs[c])
        rows[STATE].append(obs["state"])
        rows[PHYSICS].append(obs["physics"])
        rows[ACTION].append(action)
        if cfg.action_noise:
            action = action.copy()
            action[:4] += noise.normal(0.0, cfg.action_noise, 4).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        rows[REWARD].append([reward])
        rows[SUCCESS].append([info["success"]])
        rows[DONE].append([terminated or truncated])
        if terminated or truncated:
            break
    success = bool(info["success"]) and all(
        is_stacked(env.scene, StackTask.parse(stack), ignore_robot=True) for stack in start.keep)
    meta = EpisodeMeta(attempt=attempt, seed=seed, object_set=object_set,
                       objects=info["objects"], task=task.text, teacher=teacher.name,
                       success=success, length=len(rows[ACTION]))
    if cfg.successful_only and not success:
        return meta, None
    return meta, {k: np.asarray(v, dtype=_DTYPES.get(k, np.uint8)) for k, v in rows.items()}


def run_attempt(cfg: CollectConfig, attempt: int, staging_root: str) -> dict:
    """Roll out one attempt and stage it (local workers share the staging directory)."""
    return _stage(Staging(Path(staging_root)), *rollout_attempt(cfg, attempt))


def _stage(staging: Staging, meta: EpisodeMeta, frames: dict | None,
           compress: bool = True) -> dict:
    staging.write(meta, frames, compress)
    return asdict(meta) | {"kept": frames is not None}


_DTYPES = {STATE: np.float32, PHYSICS: np.float64, ACTION: np.float32, REWARD: np.float32,
           SUCCESS: bool, DONE: bool}


def staging_path(out: Path) -> Path:
    return out.with_name(out.name + ".staging")


def _check_resume(cfg: CollectConfig, staging: Staging) -> None:
    saved = staging.root / "config.json"
    mine = {k: v for k, v in asdict(cfg).items()
            if k not in ("workers", "ray", "episodes", "extra", "resume", "max_attempts")}
    mine["sets"], mine["stacked"] = list(mine["sets"]), list(mine["stacked"])
    mine["state"] = list(STATE_NAMES)
    if saved.exists():
        theirs = json.loads(saved.read_text())
        theirs.setdefault("state", list(STATE_NAMES[:8]))  # none: staged before the wrist load
        diff = sorted(k for k in mine if k != "state" and k in theirs and theirs[k] != mine[k])
        # a missing setting came after the run was staged: it counts as the default
        if diff:
            raise ValueError(f"--resume with different settings than the staged run: "
                             f"{', '.join(diff)}; use the same flags or a new --out")
        if theirs["state"] != mine["state"]:
            raise ValueError(f"--resume: {staging.root} was staged with a "
                             f"{len(theirs['state'])}-component state, this version records "
                             f"{len(STATE_NAMES)}; collect into a new --out")
    else:
        saved.write_text(json.dumps(mine))


@writes_output("collect", lambda cfg, *_, **__: cfg.out)
def collect(cfg: CollectConfig, progress: bool = True) -> Path:
    """Collect ``cfg.episodes`` episodes into a LeRobot dataset at ``cfg.out``.

    One function: the resume check, the workers and the writer loop read in the order they
    run.
    """
    cfg.validate()
    out = Path(cfg.out)
    if is_dataset(out):
        if not cfg.resume:
            raise FileExistsError(f"{out} already holds a finished dataset; choose a new --out "
                                  "(--resume with the same flags checks that it is complete)")
        made = read_metadata(out)
        episodes = made.get("episodes", [])
        report_complete(out, made | {"episodes": len(episodes)},
                        {k: getattr(cfg, k) for k in FINISHED_SETTINGS},
                        f"{len(episodes)} episodes, {sum(e['length'] for e in episodes)} frames")
        return out
    staging = Staging(staging_path(out))
    if any(staging.root.glob("attempt_*")) and not cfg.resume:
        raise FileExistsError(f"an interrupted collection is staged in {staging.root}; pass "
                              "--resume to continue it, or delete that directory")
    _check_resume(cfg, staging)
    done = staging.done()
    probe = RGBStackingEnv(object_set=cfg.sets[0], image_size=cfg.image_size,
                           condition=cfg.scene_condition())
    features = recording_features(list(CAMERA_NAMES), cfg.image_size,
                                  probe.scene.state_size(), cfg.use_videos)
    probe.close()
    writer = DatasetWriter(out, cfg.repo_id or f"local/{out.name}", 20, features,
                           use_videos=cfg.use_videos, vcodec=cfg.vcodec)
    max_attempts = cfg.max_attempts or 10 * cfg.episodes
    if cfg.attempts():
        max_attempts = min(max_attempts, cfg.attempts())
    bar = tqdm(total=cfg.episodes, desc=f"collect {cfg.teacher}", unit="ep", disable=not progress)
    written, next_write, next_attempt = 0, 0, 0
    in_flight: dict[Future, int] = {}
    in_memory: dict[int, dict] = {}  # episodes received from Ray workers, not yet written
    with make_pool(cfg.workers, cfg.ray) as pool:
        try:
            while True:
                # Write finished attempts in attempt order: the dataset never depends on timing.
                while next_write in done and written < cfg.episodes:
                    meta = done[next_write]
                    if meta["kept"]:
                        frames = in_memory.pop(next_write, None) or staging.frames(next_write)
                        writer.add_episode(frames, meta["task"], meta)
                        written += 1
                        bar.update()
                    next_write += 1
                kept = sum(1 for a, m in done.items() if m["kept"] and a >= next_write)
                if written >= cfg.episodes:
                    break
                while (len(in_flight) < 2 * max(1, cfg.workers)
                       and written + kept + len(in_flight) < cfg.episodes):
                    while next_attempt in done or next_attempt in in_flight.values():
                        next_attempt += 1
                    if next_attempt >= max_attempts:
                        break
                    # Ray workers may run elsewhere: they send episodes back to be staged.
                    job = (pool.submit(rollout_attempt, cfg, next_attempt) if cfg.ray else
                           pool.submit(run_attempt, cfg, next_attempt, str(staging.root)))
                    in_flight[job] = next_attempt
                if not in_flight and cfg.attempts():
                    raise RuntimeError(
                        f"only {written + kept} of {cfg.episodes} episodes from the "
                        f"{cfg.attempts()} starts in {cfg.starts}; lower --episodes or record "
                        "more starts")
                if not in_flight:
                    raise RuntimeError(
                        f"only {written + kept} of {cfg.episodes} episodes after {max_attempts} "
                        f"attempts (teacher {cfg.teacher!r} rarely succeeds?); "
                        "raise --max-attempts")
                finished, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
                for future in finished:
                    in_flight.pop(future)
                    if cfg.ray:  # staged here, uncompressed: this process is the writer
                        episode, frames = future.result()
                        meta = _stage(staging, episode, frames, compress=False)
                        if frames is not None:
                            in_memory[episode.attempt] = frames
                    else:
                        meta = future.result()
                    done[meta["attempt"]] = meta
                successes = [m["success"] for m in done.values()]
                bar.set_postfix(success=f"{np.mean(successes):.0%}", attempts=len(done))
        except BaseException:
            for future in in_flight:
                future.cancel()
            raise
        finally:
            bar.close()
    info = {"teacher": cfg.teacher, "sets": list(cfg.sets), "task": cfg.task,
            "stacked": list(cfg.stacked), "released": cfg.released, "toppled": cfg.toppled,
            "starts": cfg.starts,
            "condition": cfg.scene_condition(),
            "successful_only": cfg.successful_only, "action_noise": cfg.action_noise,
            "seed": cfg.seed, "extra": cfg.extra}
    path = writer.finish(info)
    shutil.rmtree(staging.root)
    return path
