"""One closed-loop episode of a teacher (or student) in the RGB-stacking environment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.tasks import Task
from de_distill.teachers.base import Teacher


class PolicyError(RuntimeError):
    """A policy produced an unusable action or raised."""


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode."""

    success: bool
    """Whether the sparse stacking criterion held long enough."""
    steps: int
    """Control steps taken."""
    episode_return: float
    """Sum of shaped rewards."""


def act_checked(policy: Teacher, observation: dict[str, np.ndarray], step: int) -> np.ndarray:
    """The policy's action, or a PolicyError naming the policy and the step."""
    try:
        action = np.asarray(policy.act(observation), dtype=np.float32)
    except Exception as exc:  # a policy's own failure, reported with its name and step
        raise PolicyError(f"policy {policy.name!r} raised at step {step}: {exc}") from exc
    if action.shape != (5,) or not np.all(np.isfinite(action)):
        raise PolicyError(
            f"policy {policy.name!r} gave action {action.tolist()} at step {step}: "
            "need 5 finite values [vx, vy, vz, wz, grip]"
        )
    return action


def run_episode(
    env: RGBStackingEnv,
    policy: Teacher,
    *,
    seed: int,
    task: Task,
    frames: list[np.ndarray] | None = None,
) -> EpisodeResult:
    """Roll ``policy`` out for one episode; append ``env.render()`` frames if given a list."""
    obs, info = env.reset(seed=seed, options={"task": task})
    policy.reset(task)
    total = 0.0
    for step in range(env.config.max_steps):
        action = act_checked(policy, obs, step)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if frames is not None:
            frames.append(env.render())
        if terminated or truncated:
            break
    return EpisodeResult(bool(info["success"]), int(info["step"]), total)
