"""Plug-in teachers for tests, loaded as ``plugin:tests.teachers.plugin_teachers:NAME``."""

import os
import signal
from pathlib import Path

import numpy as np

from de_distill.teachers import Teacher, make_teacher


class IdleTeacher(Teacher):
    """Never moves: never succeeds."""

    name = "idle"

    def reset(self, task):
        self.task = task

    def act(self, observation):
        return np.zeros(5, dtype=np.float32)


class BrokenTeacher(IdleTeacher):
    name = "broken"

    def act(self, observation):
        if observation["state"][2] < 10:
            raise RuntimeError("motor driver exploded")
        return super().act(observation)


def make_idle():
    return IdleTeacher()


def make_broken():
    return BrokenTeacher()


def make_not_a_teacher():
    return object()


class KillOnceTeacher(Teacher):
    """The scripted expert, except that the first process to reach its 60th action kills
    itself with SIGKILL (once per marker file named by ``DE_DISTILL_KILL_MARKER``)."""

    name = "kill-once"

    def __init__(self):
        self.expert = make_teacher("scripted")
        self.calls = 0

    def bind(self, env):
        self.expert.bind(env)

    def reset(self, task):
        self.expert.reset(task)

    def act(self, observation):
        self.calls += 1
        marker = Path(os.environ["DE_DISTILL_KILL_MARKER"])
        if self.calls == 60 and not marker.exists():
            marker.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        return self.expert.act(observation)


def make_kill_once():
    return KillOnceTeacher()


def load_idle(target, **kwargs):
    """A ``PREFIX:PATH`` loader (entry-point group ``de_distill.teacher_loaders``)."""
    teacher = IdleTeacher()
    teacher.source = target
    return teacher
