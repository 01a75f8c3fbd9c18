"""DAgger rounds: the student acts, the teacher labels every state the student visits."""

from __future__ import annotations

import numpy as np

from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.policy_teacher import StudentTeacher
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.tasks import Task
from de_distill.teachers import make_teacher


def dagger_round(policy: ExecutorPolicy, teacher_spec: str, sets: tuple[str, ...],
                 task: Task, episodes: int, seed: int, stacked: tuple[str, ...] = (), *,
                 max_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``episodes`` student episodes of at most ``max_steps`` over ``sets`` (seeds from
    ``seed``): the student's views uint8 (n, cams, H, W, 3), states and the teacher's actions,
    and the student's success rate. Every second episode (the odd ones) starts with the
    ``stacked`` pairs built."""
    images, states, actions, wins = [], [], [], 0
    teacher = make_teacher(teacher_spec)
    for i in range(episodes):
        env = RGBStackingEnv(object_set=sets[i % len(sets)], max_steps=max_steps)
        student = StudentTeacher(policy)
        for agent in (student, teacher):
            agent.bind(env)
        obs, _ = env.reset(seed=seed + i,
                           options={"task": task, "stacked": list(stacked) if i % 2 else []})
        student.reset(task)
        teacher.reset(task)
        for _ in range(env.config.max_steps):
            views = student.inputs(obs)
            images.append(np.stack([views[c] for c in policy.config.cameras]))
            states.append(obs["state"])
            actions.append(np.asarray(teacher.act(obs), dtype=np.float32))
            obs, _, terminated, truncated, info = env.step(student.act(obs))
            if terminated or truncated:
                break
        wins += info["success"]
        env.close()
    return np.stack(images), np.stack(states), np.stack(actions), wins / episodes
