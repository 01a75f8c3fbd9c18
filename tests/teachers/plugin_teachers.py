"""Plug-in teachers for tests, loaded as ``plugin:tests.teachers.plugin_teachers:NAME``."""

import numpy as np

from de_distill.teachers import Teacher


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
