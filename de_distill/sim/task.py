"""The stacking task for any ordered colour pair: sparse success and staged shaped reward."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from de_distill.sim.objects import COLOURS, PROP_NAMES
from de_distill.sim.scene import Scene

SUCCESS_XY_TOLERANCE = 0.05
"""Max horizontal distance of TOP's and BOTTOM's centres for a stack (m)."""
SUCCESS_MIN_HEIGHT = 0.02
"""TOP's centre must be this much above BOTTOM's centre (m)."""
LEAVE_HEIGHT = 0.1
"""Stack-and-leave stage: the TCP this far above TOP, gripper released (m)."""


class MalformedTaskError(ValueError):
    """A task string that follows no task's wording (as opposed to naming a bad colour)."""


_PAIR = re.compile(r"^\s*(?:stack\s+)?(\w+)(?:[\s_-]+on[\s_-]+)(\w+)\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class StackTask:
    """Stack the ``top`` coloured object on the ``bottom`` one."""

    top: str = "red"
    """Colour of the object to pick up."""
    bottom: str = "blue"
    """Colour of the object to stack on."""

    def __post_init__(self) -> None:
        for colour in (self.top, self.bottom):
            if colour not in PROP_NAMES:
                raise ValueError(
                    f"unknown colour {colour!r}; choose from {', '.join(PROP_NAMES)}")
        if self.top == self.bottom:
            raise ValueError(f"cannot stack {self.top} on itself; pick two different colours")

    @classmethod
    def parse(cls, spec: str | tuple[str, str] | StackTask) -> StackTask:
        """Accept a ``StackTask``, ``("red", "blue")``, ``"red-on-blue"``, ``"stack red on blue"``.
        """
        if isinstance(spec, StackTask):
            return spec
        if isinstance(spec, tuple | list) and len(spec) == 2:
            return cls(str(spec[0]).lower(), str(spec[1]).lower())
        match = _PAIR.match(str(spec))
        if match is None:
            raise MalformedTaskError(
                f"malformed task {spec!r}; write 'stack TOP on BOTTOM' or 'TOP-on-BOTTOM' "
                f"with colours from {', '.join(PROP_NAMES)}"
            )
        return cls(match.group(1).lower(), match.group(2).lower())

    @property
    def name(self) -> str:
        """Pair name as used in tables, e.g. ``red-on-blue``."""
        return f"{self.top}-on-{self.bottom}"

    @property
    def text(self) -> str:
        """Task string, e.g. ``stack red on blue``."""
        return f"stack {self.top} on {self.bottom}"

    @property
    def objects(self) -> tuple[str, ...]:
        """The objects the task names, in the executor's argument order."""
        return (self.top, self.bottom)

    @property
    def distractors(self) -> tuple[str, ...]:
        return tuple(c for c in COLOURS if c not in (self.top, self.bottom))


ALL_PAIRS: tuple[StackTask, ...] = tuple(
    StackTask(a, b) for a in COLOURS for b in COLOURS if a != b
)
"""The six ordered colour pairs."""


def tolerance(distance: float, margin: float) -> float:
    """1 at zero distance, smoothly falling to ~0.1 at ``margin`` (dm_control-style gaussian)."""
    return float(np.exp(-0.5 * (distance / margin) ** 2 * 4.6))


def is_stacked(scene: Scene, task: StackTask, *, ignore_robot: bool = False) -> bool:
    """The benchmark's sparse stacking criterion for ``task`` in the current state."""
    top, bottom = scene.object_pos(task.top), scene.object_pos(task.bottom)
    if np.linalg.norm(top[:2] - bottom[:2]) > SUCCESS_XY_TOLERANCE:
        return False
    if top[2] - bottom[2] <= SUCCESS_MIN_HEIGHT:
        return False
    top_geom = scene.object_geom[task.top]
    if scene.touching(top_geom, scene.basket_geoms):
        return False
    if not ignore_robot and scene.touching(top_geom, scene.robot_geoms):
        return False
    return scene.touching(top_geom, {scene.object_geom[task.bottom]})


def stage_rewards(scene: Scene, task: StackTask) -> dict[str, float]:
    """Progress in [0, 1] of each benchmark stage for ``task``."""
    tcp = scene.tcp_pos()
    top_v, bottom_v = scene.object_vertices(task.top), scene.object_vertices(task.bottom)
    top, bottom = top_v.mean(0), bottom_v.mean(0)
    grasped = scene.grasped_object() == task.top
    reach = tolerance(float(np.linalg.norm(tcp - top)), 0.1)
    lifted_by = top_v[:, 2].min() - bottom_v[:, 2].max()
    lift = float(grasped) * tolerance(max(0.0, 0.03 - lifted_by), 0.05)
    hover = float(grasped and lifted_by > 0.0) * tolerance(
        float(np.linalg.norm(top[:2] - bottom[:2])), 0.05)
    stacked = is_stacked(scene, task)
    leave = float(stacked and not grasped) * tolerance(
        max(0.0, top[2] + LEAVE_HEIGHT - tcp[2]), 0.05)
    return {
        "reach_grasp": 0.5 * reach + 0.5 * float(grasped),
        "lift": lift,
        "hover": hover,
        "stack": float(is_stacked(scene, task, ignore_robot=True)),
        "stack_leave": leave,
    }


def shaped_reward(stages: dict[str, float]) -> float:
    """Staged reward in [0, 1] from a task's stages in their order: the furthest stage
    reached counts, with its progress."""
    return max((k + progress) / len(stages) for k, progress in enumerate(stages.values())
               if k == 0 or progress > 0.0)
