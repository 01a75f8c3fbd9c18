"""Teachers: the policies whose episodes are recorded and distilled."""

from de_distill.teachers import (
    lerobot_policy,  # noqa: F401  (registers lerobot:PATH)
    skills,  # noqa: F401  (registers skills:SKILL=SPEC,...)
)
from de_distill.teachers.base import TEACHERS, Teacher, make_teacher, register_teacher
from de_distill.teachers.scripted import ExpertConfig, ScriptedExpert, expert_action

__all__ = [
    "TEACHERS", "ExpertConfig", "ScriptedExpert", "Teacher", "expert_action", "make_teacher",
    "register_teacher",
]
