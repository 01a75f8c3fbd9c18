"""Environment wrappers for RL fine-tuning of the executor, and their vectorised form.

Three small wrappers, composed in :func:`make_finetune_env`:

- :class:`RandomTask` draws every episode's colour pair and object set (seeded);
- :class:`PrivilegedObservation` adds ``obs["privileged"]``, the critic's task-relative state
  (the actor never sees it: asymmetric actor-critic);
- :class:`DispatcherObservation` replaces the camera images by the dispatcher's views of the
  current task, stacked as ``obs["views"]`` (cameras, H, W, 3) uint8.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np

from de_distill.dispatcher import Dispatcher, scene_dispatcher
from de_distill.parallel import die_with_parent
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.task import StackTask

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
        self._dispatcher.set_task(base.task.text)
        return self._views(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._views(obs), reward, terminated, truncated, info


def make_finetune_env(pairs: Sequence[str], sets: Sequence[str], representation: str,
                      backend: str, cameras: Sequence[str], image_size: int = 64,
                      max_steps: int = 400,
                      cell_weights: Mapping[str, float] | None = None,
                      edge_method: str = "canny") -> gym.Env:
    """One fine-tuning environment: random task (see :class:`RandomTask`), dispatcher views,
    privileged critic state."""
    env = RGBStackingEnv(object_set=sets[0], image_size=image_size, max_steps=max_steps,
                         cameras=tuple(cameras))
    return DispatcherObservation(PrivilegedObservation(RandomTask(env, pairs, sets,
                                                                  cell_weights)),
                                 representation, backend, cameras, edge_method)


def make_vector_env(num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
    """``num_envs`` fine-tuning environments, one process each (same-step autoreset)."""
    fn = partial(make_finetune_env, **kwargs)
    if num_envs == 1:
        return gym.vector.SyncVectorEnv([fn], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    in_worker = partial(_worker_env, os.getpid(), fn)
    return gym.vector.AsyncVectorEnv([in_worker] * num_envs, context="spawn",
                                     autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def _worker_env(parent: int, make: Callable[[], gym.Env]) -> gym.Env:
    """An environment built in a vector-env worker process that dies with its parent."""
    die_with_parent(parent)
    return make()
