"""Every task the environment knows (stacking and lifting), parsed from one string, and its
goal and stages in the current state."""

from __future__ import annotations

from de_distill.sim.lift import LiftTask, is_lifted, lift_stage_rewards
from de_distill.sim.objects import PROP_NAMES
from de_distill.sim.scene import Scene
from de_distill.sim.task import MalformedTaskError, StackTask, is_stacked, stage_rewards

Task = StackTask | LiftTask
"""A task of the environment: the objects it names and what counts as done."""
SKILLS: tuple[str, ...] = ("stack", "lift")
"""The skill (the executor's verb) of each kind of task."""


def task_skill(task: Task) -> str:
    """The skill ``task`` needs: ``stack`` or ``lift``."""
    return "lift" if isinstance(task, LiftTask) else "stack"


def parse_task(spec: str | tuple[str, ...] | Task) -> Task:
    """A stack (``"red-on-blue"``, ``"stack red on blue"``, ``("red", "blue")``) or a lift
    (``"lift-red"``, ``"lift red"``, ``("red",)``) task."""
    if isinstance(spec, StackTask | LiftTask):
        return spec
    if isinstance(spec, tuple | list):
        return LiftTask(str(spec[0]).lower()) if len(spec) == 1 else StackTask.parse(spec)
    if str(spec).strip().lower().startswith("lift"):
        return LiftTask.parse(spec)
    try:
        return StackTask.parse(spec)
    except MalformedTaskError:
        raise MalformedTaskError(f"malformed task {spec!r}; write 'TOP-on-BOTTOM' (or 'stack "
                                 f"TOP on BOTTOM') or 'lift-OBJECT' with colours from "
                                 f"{', '.join(PROP_NAMES)}") from None


def goal_holds(scene: Scene, task: Task, rest_height: float) -> bool:
    """Whether ``task``'s goal state holds now (``rest_height``: a lifted object's centre
    height when the task began)."""
    if isinstance(task, LiftTask):
        return is_lifted(scene, task, rest_height)
    return is_stacked(scene, task)


def task_stages(scene: Scene, task: Task, rest_height: float) -> dict[str, float]:
    """Progress in [0, 1] of each stage of ``task``, in order."""
    if isinstance(task, LiftTask):
        return lift_stage_rewards(scene, task, rest_height)
    return stage_rewards(scene, task)
