"""The Teacher interface and the registry of teacher implementations."""

from __future__ import annotations

import abc
import importlib
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

import numpy as np

from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.task import StackTask
from de_distill.sim.tasks import Task


class Teacher(abc.ABC):
    """A policy that drives the RGB-stacking environment and can label states."""

    name: str = "teacher"
    """Short name recorded in datasets and tables."""
    trained_task: Task | None = StackTask("red", "blue")
    """The task this teacher was trained for (``None``: any task)."""

    def bind(self, env: RGBStackingEnv) -> None:  # noqa: B027 - optional hook
        """Attach to the environment the teacher will act in (privileged teachers use it)."""

    @abc.abstractmethod
    def reset(self, task: Task) -> None:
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


BUILT_IN_TEACHERS = {"pretrained": "de_distill.distill.policy_teacher:pretrained_teacher"}
BUILT_IN_LOADERS = {"checkpoint": "de_distill.distill.policy_teacher:load_checkpoint",
                    "ensemble": "de_distill.distill.policy_teacher:load_ensemble"}
"""This package's own policy teachers (``pretrained``) and loaders (``checkpoint:PATH``,
``ensemble:PATH+PATH``) as
``MODULE:FACTORY``, imported when named: they live with the students, which this module must
not import."""


ENTRY_POINT_GROUP = "de_distill.teachers"
"""Python entry-point group under which packages can publish teacher factories."""
LOADER_GROUP = "de_distill.teacher_loaders"
"""Entry-point group of other packages' ``PREFIX:PATH`` teacher loaders."""


def _entry_point(group: str, name: str):
    found = [ep for ep in entry_points(group=group) if ep.name == name]
    return found[0].load() if found else None


def _load_plugin(target: str) -> Callable[..., Teacher]:
    """``module:factory`` (imported only because the user named it) or an entry-point name."""
    if ":" in target:
        module_name, _, attr = target.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:
            raise ValueError(f"plug-in teacher {target!r}: cannot import {module_name!r} "
                             f"({type(exc).__name__}: {exc})") from None
        factory = getattr(module, attr, None)
        if factory is None:
            raise ValueError(f"plug-in teacher {target!r}: {module_name!r} has no {attr!r}")
        return factory
    factory = _entry_point(ENTRY_POINT_GROUP, target)
    if factory is None:
        raise ValueError(f"no teacher entry point {target!r} in group {ENTRY_POINT_GROUP!r}; "
                         "write plugin:MODULE:FACTORY for a factory in a module")
    return factory


def make_teacher(spec: str, **kwargs: Any) -> Teacher:
    """Build a teacher: a registered name, ``lerobot:PATH`` or ``plugin:MODULE:FACTORY``."""
    kind, sep, target = spec.partition(":")
    if sep and kind in BUILT_IN_LOADERS:
        return _load_plugin(BUILT_IN_LOADERS[kind])(target, **kwargs)
    loader = LOADERS.get(kind) or (_entry_point(LOADER_GROUP, kind) if sep else None)
    if sep and loader is not None:
        return loader(target, **kwargs)
    if sep and kind == "plugin":
        teacher = _load_plugin(target)(**kwargs)
        missing = [m for m in ("reset", "act") if not callable(getattr(teacher, m, None))]
        if missing:
            raise ValueError(f"plug-in teacher {target!r} returned {type(teacher).__name__}, "
                             f"which lacks {', '.join(missing)}()")
        return teacher
    if spec in BUILT_IN_TEACHERS:
        return _load_plugin(BUILT_IN_TEACHERS[spec])(**kwargs)
    factory = TEACHERS.get(spec) or _entry_point(ENTRY_POINT_GROUP, spec)
    if factory is None:
        names = sorted({*TEACHERS, *BUILT_IN_TEACHERS,
                        *(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))})
        raise ValueError(f"unknown teacher {spec!r}; choose from {', '.join(names)}, "
                         "lerobot:PATH, checkpoint:PATH, ensemble:PATH+PATH, "
                         "plugin:MODULE:FACTORY, "
                         "skills:SKILL=SPEC,...")
    return factory(**kwargs)


LOADERS: dict[str, Callable[..., Teacher]] = {}
"""Teachers loaded from a path, by prefix (``lerobot:PATH``, ``checkpoint:PATH``)."""
