"""Closed-loop episodes of dispatcher programs (the executor called in sequence)."""

from __future__ import annotations

from dataclasses import dataclass

from de_distill.dispatcher.programs import Program, ProgramCursor
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.task import StackTask, is_stacked
from de_distill.teachers.base import Teacher
from de_distill.teachers.rollout import act_checked


@dataclass(frozen=True)
class ProgramResult:
    success: bool
    """All goal stacks hold at the end."""
    calls_succeeded: tuple[bool, ...]
    """Whether each call's own sub-task succeeded while it was active."""
    steps: int


def run_program(env: RGBStackingEnv, policy: Teacher, program: Program, *, seed: int,
                switch: str = "success", time_limit: int = 300) -> ProgramResult:
    """Run ``program`` with ``policy`` as its executor; the episode lasts all calls' limits.

    ``env`` must not end episodes on success and must allow ``time_limit`` steps per call.
    """
    budget = time_limit * len(program.calls)
    if env.config.terminate_on_success or env.config.max_steps < budget:
        raise ValueError(f"program episodes need RGBStackingEnv(terminate_on_success=False, "
                         f"max_steps>={budget})")
    cursor = ProgramCursor(program, switch, time_limit)
    first = StackTask(*cursor.call.args)
    obs, info = env.reset(seed=seed, options={"task": first})
    policy.reset(first)
    succeeded = [False] * len(program.calls)
    steps = 0
    for steps in range(1, budget + 1):
        obs, _, _, _, info = env.step(act_checked(policy, obs, steps - 1))
        succeeded[cursor.index] |= bool(info["success"])
        finished = cursor.last and succeeded[cursor.index]
        if finished:
            break
        if cursor.update(bool(info["success"])):
            task = env.set_task(StackTask(*cursor.call.args))
            policy.reset(task)
    goal = all(is_stacked(env.scene, StackTask(top, bottom)) for top, bottom in program.goal)
    return ProgramResult(goal, tuple(succeeded), steps)
