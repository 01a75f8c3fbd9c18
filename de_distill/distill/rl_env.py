"""Environment wrappers for RL fine-tuning of the executor, and their vectorised form.

Five small wrappers, composed in :func:`make_finetune_env`:

- :class:`RandomTask` draws every episode's colour pair and object set (seeded);
- :class:`ProgramEpisodes` turns a share of the episodes into dispatcher programs and marks
  where each executor call ends (self-imitation);
- :class:`ExpertLabels` adds the privileged scripted expert's action for every observation
  (self-imitation's DAgger variant);
- :class:`PrivilegedObservation` adds ``obs["privileged"]``, the critic's task-relative state
  (the actor never sees it: asymmetric actor-critic);
- :class:`DispatcherObservation` replaces the camera images by the dispatcher's views of the
  current task, stacked as ``obs["views"]`` (cameras, H, W, 3) uint8.

One module for the five, past the usual length: each is small, and they are only ever
composed together, in the order :func:`make_finetune_env` stacks them.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np

from de_distill.dispatcher import Dispatcher, ExecutorCall, scene_dispatcher
from de_distill.dispatcher.programs import (
    PROGRAMS,
    Program,
    ProgramCursor,
    make_program,
    program_calls,
)
from de_distill.parallel import child_context, die_with_parent
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.objects import COLOURS, EXTRA_PROP
from de_distill.sim.task import StackTask, is_stacked
from de_distill.teachers.program_rollout import program_condition
from de_distill.teachers.scripted import expert_action

PRIVILEGED_NAMES: tuple[str, ...] = (
    "tcp_x", "tcp_y", "tcp_z",
    "top_minus_tcp_x", "top_minus_tcp_y", "top_minus_tcp_z",
    "bottom_minus_top_x", "bottom_minus_top_y", "bottom_minus_top_z",
    "top_grasped",
    "stage_reach_grasp", "stage_lift", "stage_hover", "stage_stack", "stage_stack_leave",
    "time_fraction",
)
"""The critic's privileged inputs (object centres from the simulator, not from images)."""


def cell_key(object_set: str, pair: str) -> str:
    """The name of a (set, pair) cell: ``SET/PAIR``."""
    return f"{object_set}/{pair}"


class RandomTask(gym.Wrapper):
    """Draw each episode's task from ``pairs`` and its object set from ``sets``.

    Uniformly and independently, or, given ``cell_weights`` (``{"SET/PAIR": weight}``, the
    missing cells weighing 0), one (set, pair) cell in proportion to its weight. The draws
    come from a generator seeded by the first ``reset(seed=...)``, so a seeded vectorised run
    is reproducible; explicit reset options take precedence.
    """

    def __init__(self, env: gym.Env, pairs: Sequence[str], sets: Sequence[str],
                 cell_weights: Mapping[str, float] | None = None) -> None:
        super().__init__(env)
        if not pairs or not sets:
            raise ValueError("RandomTask needs at least one pair and one object set")
        self.pairs = tuple(StackTask.parse(p) for p in pairs)
        self.sets = tuple(sets)
        self._cells: list[tuple[str, StackTask]] | None = None
        if cell_weights is not None:
            self._cells = [(s, p) for s in self.sets for p in self.pairs]
            unknown = set(cell_weights) - {cell_key(s, p.name) for s, p in self._cells}
            weights = np.array([cell_weights.get(cell_key(s, p.name), 0.0)
                                for s, p in self._cells])
            if unknown or (weights < 0).any() or weights.sum() <= 0:
                raise ValueError(f"cell weights {dict(cell_weights)} must be >= 0 over "
                                 "SET/PAIR cells of the given sets and pairs, not all 0")
            self._cell_p = weights / weights.sum()
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        options = dict(options or {})
        if self._cells is None:
            task = self.pairs[self._rng.integers(len(self.pairs))]
            object_set = self.sets[self._rng.integers(len(self.sets))]
        else:
            object_set, task = self._cells[self._rng.choice(len(self._cells), p=self._cell_p)]
        options.setdefault("task", task)
        options.setdefault("object_set", object_set)
        return self.env.reset(seed=seed, options=options)


def call_job(program: Program, index: int) -> str:
    """The name of a program's call as a fine-tuning job: ``PROGRAM:K`` (K from 1), or the
    pair's name for a single pair."""
    return program.name if len(program.calls) == 1 else f"{program.name}:{index + 1}"


class ProgramEpisodes(gym.Wrapper):
    """Make a share of the episodes dispatcher programs, and mark where each call ends.

    With probability ``fraction`` an episode runs one of ``programs`` over the scene's objects
    in a random order (four-object programs in the ``four-objects`` scene); other episodes
    are the single pair the wrapped environment draws (a one-call program). A call succeeds
    when the environment reports success and every earlier call's stack still stands; the
    task then moves to the next call, as it does after ``call_steps`` steps; the episode
    terminates on the last call's success and is truncated when that call's time runs out.
    The wrapped environment must not end episodes itself (``terminate_on_success=False``,
    ``max_steps`` >= ``call_steps`` x the longest program's calls). A ``switch_starts``
    share of the programs starts at a later call's switch point: the earlier calls' stacks
    built into the initial state (``RGBStackingEnv``'s ``stacked`` option), the hand where
    the seed put it.

    Every info names the ``job`` (:func:`call_job`) the next observation serves, and
    ``call_end``: 1 if a call succeeded with this step, 0 if one ran out of time, -1 if none
    ended, with that call's ``ended_job``.
    """

    def __init__(self, env: gym.Env, programs: Sequence[str], fraction: float,
                 call_steps: int, base_condition: str = "none",
                 switch_starts: float = 0.0) -> None:
        super().__init__(env)
        base: RGBStackingEnv = env.unwrapped
        longest = max(map(program_calls, programs), default=1)
        if base.config.terminate_on_success or base.config.max_steps < call_steps * longest:
            raise ValueError(f"ProgramEpisodes needs RGBStackingEnv(terminate_on_success=False,"
                             f" max_steps>={call_steps * longest})")
        if not (0.0 <= fraction <= 1.0 and 0.0 <= switch_starts <= 1.0):
            raise ValueError(f"program fraction {fraction} and switch starts {switch_starts} "
                             "must be in [0, 1]")
        self.programs, self.fraction, self.call_steps = tuple(programs), fraction, call_steps
        self.base_condition, self.switch_starts = base_condition, switch_starts
        self._rng = np.random.default_rng()
        self._cursor: ProgramCursor | None = None

    def _draw(self, name: str) -> Program:
        """Program ``name`` over the first objects of a random order of its scene's."""
        n = PROGRAMS[name][1]
        scene = COLOURS + ((EXTRA_PROP,) if n == 4 else ())
        return make_program(name, tuple(str(o) for o in self._rng.permutation(scene)[:n]))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, 1])
        options = dict(options or {})
        program, start = None, 0
        if self.programs and self._rng.random() < self.fraction:
            program = self._draw(self.programs[self._rng.integers(len(self.programs))])
            if self._rng.random() < self.switch_starts:
                start = int(self._rng.integers(1, len(program.calls)))
                options["stacked"] = [call.args for call in program.calls[:start]]
            options["task"] = StackTask(*program.calls[start].args)
            options["condition"] = program_condition(program, self.base_condition)
        elif self.programs:
            options["condition"] = self.base_condition
        obs, info = self.env.reset(seed=seed, options=options)
        base: RGBStackingEnv = self.env.unwrapped
        if program is None:
            task = base.task
            program = Program(task.name, (ExecutorCall("stack", (task.top, task.bottom)),))
        self._cursor = ProgramCursor(program, "success", self.call_steps)
        self._cursor.index = start
        return obs, info | {"job": call_job(program, start), "call_end": -1, "ended_job": ""}

    def step(self, action):
        obs, reward, _, _, info = self.env.step(action)
        cursor, base = self._cursor, self.env.unwrapped
        standing = all(is_stacked(base.scene, StackTask(*call.args), ignore_robot=True)
                       for call in cursor.program.calls[:cursor.index])
        won = bool(info["success"]) and standing
        ended_job = call_job(cursor.program, cursor.index)
        timed_out = cursor.last and cursor.steps_in_call + 1 >= cursor.time_limit
        switched = cursor.update(won)
        terminated = cursor.last and won and not switched
        truncated = timed_out and not terminated
        if switched:
            base.set_task(StackTask(*cursor.call.args))
        ended = switched or terminated or truncated
        info = info | {"success": terminated, "job": call_job(cursor.program, cursor.index),
                       "call_end": int(won) if ended else -1,
                       "ended_job": ended_job if ended else ""}
        return obs, reward, terminated, truncated, info


class ExpertLabels(gym.Wrapper):
    """Put in every info the scripted expert's action for the observation returned with it
    (``expert_action``, for the current task): the privileged labels of DAgger."""

    def _label(self, info: dict[str, Any]) -> dict[str, Any]:
        base: RGBStackingEnv = self.env.unwrapped
        return info | {"expert_action": expert_action(base.scene, base.task)}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, self._label(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._label(info)


class PrivilegedObservation(gym.Wrapper):
    """Add ``obs["privileged"]``: TCP, top and bottom object centres, stage progress, time."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Dict(
            dict(env.observation_space.spaces) | {"privileged": gym.spaces.Box(
                -np.inf, np.inf, (len(PRIVILEGED_NAMES),), np.float32)})

    def _features(self, info: dict[str, Any]) -> np.ndarray:
        base: RGBStackingEnv = self.env.unwrapped
        scene, task = base.scene, base.task
        tcp = scene.tcp_pos()
        top = scene.object_vertices(task.top).mean(0)
        bottom = scene.object_vertices(task.bottom).mean(0)
        stages = info["stages"]
        return np.array([
            *tcp, *(top - tcp), *(bottom - top), float(scene.grasped_object() == task.top),
            stages["reach_grasp"], stages["lift"], stages["hover"], stages["stack"],
            stages["stack_leave"], info["step"] / base.config.max_steps,
        ], dtype=np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs | {"privileged": self._features(info)}, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs | {"privileged": self._features(info)}, reward, terminated, truncated, info


class DispatcherObservation(gym.Wrapper):
    """Replace RGB cameras (and the physics state) by the dispatcher's views of the task."""

    def __init__(self, env: gym.Env, representation: str = "mask+edge", backend: str = "sim",
                 cameras: Sequence[str] = CAMERA_NAMES, edge_method: str = "canny") -> None:
        super().__init__(env)
        self.representation, self.backend, self.cameras = representation, backend, tuple(cameras)
        self.edge_method = edge_method
        self._dispatcher: Dispatcher | None = None
        self._task: StackTask | None = None
        size = env.unwrapped.config.image_size
        spaces = {k: v for k, v in env.observation_space.spaces.items()
                  if k not in CAMERA_NAMES and k != "physics"}
        spaces["views"] = gym.spaces.Box(0, 255, (len(self.cameras), size, size, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)

    def _views(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        views = self._dispatcher.views({c: obs[c] for c in self.cameras}, obs.get("physics"))
        rest = {k: v for k, v in obs.items() if k not in CAMERA_NAMES and k != "physics"}
        return rest | {"views": np.stack([views[c] for c in self.cameras])}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        base: RGBStackingEnv = self.env.unwrapped
        self._dispatcher = scene_dispatcher(base.scene, self.backend, self.representation,
                                            self.edge_method, self.cameras)
        self._task = base.task
        self._dispatcher.set_task(base.task.text)
        return self._views(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        task = self.env.unwrapped.task
        if task != self._task:  # a program moved to its next call
            self._task = task
            self._dispatcher.set_task(task.text)
        return self._views(obs), reward, terminated, truncated, info


def make_finetune_env(pairs: Sequence[str], sets: Sequence[str], representation: str,
                      backend: str, cameras: Sequence[str], image_size: int = 64,
                      max_steps: int = 400,
                      cell_weights: Mapping[str, float] | None = None,
                      edge_method: str = "canny", programs: Sequence[str] | None = None,
                      program_fraction: float = 0.0, expert_labels: bool = False,
                      switch_starts: float = 0.0) -> gym.Env:
    """One fine-tuning environment: random task (see :class:`RandomTask`), dispatcher views,
    privileged critic state; with ``programs`` (possibly empty), :class:`ProgramEpisodes`
    in between, each call ``max_steps`` long; with ``expert_labels``, :class:`ExpertLabels`."""
    if programs is None:
        env = RGBStackingEnv(object_set=sets[0], image_size=image_size, max_steps=max_steps,
                             cameras=tuple(cameras))
        tasks = RandomTask(env, pairs, sets, cell_weights)
    else:
        longest = max(map(program_calls, programs), default=1)
        env = RGBStackingEnv(object_set=sets[0], image_size=image_size, cameras=tuple(cameras),
                             max_steps=max_steps * longest, terminate_on_success=False)
        tasks = ProgramEpisodes(RandomTask(env, pairs, sets, cell_weights), programs,
                                program_fraction, max_steps, switch_starts=switch_starts)
    if expert_labels:
        tasks = ExpertLabels(tasks)
    return DispatcherObservation(PrivilegedObservation(tasks), representation, backend,
                                 cameras, edge_method)


def make_vector_env(num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
    """``num_envs`` fine-tuning environments, one process each (same-step autoreset)."""
    fn = partial(make_finetune_env, **kwargs)
    if num_envs == 1:
        return gym.vector.SyncVectorEnv([fn], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    in_worker = partial(_worker_env, os.getpid(), fn)
    context = child_context().get_start_method()  # gymnasium takes the context's name
    return gym.vector.AsyncVectorEnv([in_worker] * num_envs, context=context,
                                     autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def _worker_env(parent: int, make: Callable[[], gym.Env]) -> gym.Env:
    """An environment built in a vector-env worker process that dies with its parent."""
    die_with_parent(parent)
    return make()
