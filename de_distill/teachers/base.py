"""The Teacher interface and the registry of teacher implementations."""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import Any

import numpy as np

from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.task import StackTask


class Teacher(abc.ABC):
    """A policy that drives the RGB-stacking environment and can label states."""

    name: str = "teacher"
    """Short name recorded in datasets and tables."""
    trained_task: StackTask | None = StackTask("red", "blue")
    """The task this teacher was trained for (``None``: any task)."""

    def bind(self, env: RGBStackingEnv) -> None:  # noqa: B027 - optional hook
        """Attach to the environment the teacher will act in (privileged teachers use it)."""

    @abc.abstractmethod
    def reset(self, task: StackTask) -> None:
        """Start a new episode of ``task``."""

    @abc.abstractmethod
    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Action in [-1, 1]^5 for the current observation."""


TEACHERS: dict[str, Callable[..., Teacher]] = {}
"""Teacher factories by registered name."""


def register_teacher(name: str) -> Callable[[Callable[..., Teacher]], Callable[..., Teacher]]:
    """Class decorator: make a teacher available as ``--teacher NAME``."""

    def decorate(factory: Callable[..., Teacher]) -> Callable[..., Teacher]:
        if name in TEACHERS:
            raise ValueError(f"teacher {name!r} is already registered")
        TEACHERS[name] = factory
        return factory

    return decorate


def make_teacher(spec: str, **kwargs: Any) -> Teacher:
    """Build a teacher from its registered name."""
    factory = TEACHERS.get(spec)
    if factory is None:
        raise ValueError(f"unknown teacher {spec!r}; choose from {', '.join(sorted(TEACHERS))}")
    return factory(**kwargs)
