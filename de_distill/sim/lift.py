"""The lifting task for any coloured object: held a few centimetres above where it rested."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from de_distill.sim.objects import COLOURS, PROP_NAMES
from de_distill.sim.scene import Scene
from de_distill.sim.task import MalformedTaskError, tolerance

LIFT_HEIGHT = 0.05
"""How far above its resting height the object's centre must be held for a lift (m)."""

_LIFT = re.compile(r"^\s*lift[\s_-]+(?:the\s+)?(\w+)(?:\s+object)?\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class LiftTask:
    """Lift the ``target`` coloured object."""

    target: str = "red"
    """Colour of the object to lift."""

    def __post_init__(self) -> None:
        if self.target not in PROP_NAMES:
            raise ValueError(f"unknown colour {self.target!r}; choose from {', '.join(PROP_NAMES)}")

    @classmethod
    def parse(cls, spec: str | LiftTask) -> LiftTask:
        """Accept a ``LiftTask``, ``"lift-red"``, ``"lift red"``, ``"lift the red object"``."""
        if isinstance(spec, LiftTask):
            return spec
        match = _LIFT.match(str(spec))
        if match is None:
            raise MalformedTaskError(f"malformed task {spec!r}; write 'lift OBJECT' or "
                                     f"'lift-OBJECT' with a colour from {', '.join(PROP_NAMES)}")
        return cls(match.group(1).lower())

    @property
    def name(self) -> str:
        """Task name as used in tables, e.g. ``lift-red``."""
        return f"lift-{self.target}"

    @property
    def text(self) -> str:
        """Task string, e.g. ``lift red``."""
        return f"lift {self.target}"

    @property
    def objects(self) -> tuple[str, ...]:
        """The objects the task names, in the executor's argument order."""
        return (self.target,)

    @property
    def distractors(self) -> tuple[str, ...]:
        return tuple(c for c in COLOURS if c != self.target)


ALL_LIFTS: tuple[LiftTask, ...] = tuple(LiftTask(c) for c in COLOURS)
"""The three lift tasks."""


def is_lifted(scene: Scene, task: LiftTask, rest_height: float) -> bool:
    """The gripper holds ``task.target`` with its centre ``LIFT_HEIGHT`` above ``rest_height``
    (its centre's height when the task began)."""
    raised = scene.object_pos(task.target)[2] - rest_height
    return raised >= LIFT_HEIGHT and scene.grasped_object() == task.target


def lift_stage_rewards(scene: Scene, task: LiftTask, rest_height: float) -> dict[str, float]:
    """Progress in [0, 1] of each stage of a lift."""
    tcp, centre = scene.tcp_pos(), scene.object_pos(task.target)
    grasped = scene.grasped_object() == task.target
    reach = tolerance(float(np.linalg.norm(tcp - centre)), 0.1)
    raised = float(centre[2] - rest_height)
    return {
        "reach_grasp": 0.5 * reach + 0.5 * float(grasped),
        "lift": float(grasped) * tolerance(max(0.0, LIFT_HEIGHT - raised), 0.05),
        "hold": float(is_lifted(scene, task, rest_height)),
    }
