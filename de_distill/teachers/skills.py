"""One executor per skill behind one teacher: the dispatcher picks the executor by the task's
verb, so a sweep or a program can ask for stacks and lifts of the same controller
(``skills:stack=SPEC,lift=SPEC``)."""

from __future__ import annotations

import numpy as np

from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.tasks import SKILLS, Task, task_skill
from de_distill.teachers.base import LOADERS, Teacher, make_teacher


def parse_skills(target: str) -> dict[str, str]:
    """``stack=SPEC,lift=SPEC`` -> {skill: teacher spec}; one line naming the problem."""
    executors: dict[str, str] = {}
    for part in (p.strip() for p in target.split(",")):
        skill, sep, spec = part.partition("=")
        if not sep or not spec.strip():
            raise ValueError(f"skills:{target}: {part!r} is not SKILL=SPEC; write e.g. "
                             "skills:stack=checkpoint:RUN/best,lift=scripted")
        if skill not in SKILLS:
            raise ValueError(f"skills:{target}: unknown skill {skill!r}; choose from "
                             f"{', '.join(SKILLS)}")
        if skill in executors:
            raise ValueError(f"skills:{target}: {skill} is given twice")
        executors[skill] = spec.strip()
    return executors


class SkillTeacher(Teacher):
    """Delegates each episode (each program call) to the executor of its task's skill."""

    trained_task = None

    def __init__(self, executors: dict[str, Teacher], spec: str = "") -> None:
        self.executors = executors
        self.name = spec or "skills:" + ",".join(f"{k}={v.name}" for k, v in executors.items())
        self._active: Teacher | None = None

    def bind(self, env: RGBStackingEnv) -> None:
        for executor in self.executors.values():
            executor.bind(env)

    def reset(self, task: Task) -> None:
        skill = task_skill(task)
        if skill not in self.executors:
            raise ValueError(f"{self.name} has no executor for {skill} tasks ({task.text!r}); "
                             f"add {skill}=SPEC to the skills: spec")
        self._active = self.executors[skill]
        self._active.reset(task)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self._active is None:
            raise RuntimeError("call reset(task) before act()")
        return self._active.act(observation)


def _load(target: str, **kwargs) -> SkillTeacher:
    executors = {skill: make_teacher(spec, **kwargs)
                 for skill, spec in parse_skills(target).items()}
    return SkillTeacher(executors, f"skills:{target}")


LOADERS["skills"] = _load
