"""Closed-loop episodes of dispatcher programs (the executor called in sequence), and why
each failed one failed, read from the physics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from de_distill.dispatcher.programs import Program, ProgramCursor
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.task import StackTask, is_stacked
from de_distill.teachers.base import Teacher
from de_distill.teachers.rollout import act_checked

FAILURE_KINDS: tuple[str, ...] = ("never-grasped", "not-stacked", "knocked-over", "fell-off",
                                  "not-released")
"""Why a call failed: its top object was never grasped; grasped but never put on its bottom
one (a time-out); an earlier call's stack no longer holds (knocked over while this call ran);
its own stack formed but did not hold to the end (the top fell or was pulled off); every
stack stands at the end but the gripper still touches the last top object."""


@dataclass
class CallTrace:
    """What the physics showed during one turn of a call (a call has several when a
    dispatcher with retries repeats it)."""

    call: int
    """Index of the call (from 0)."""
    held_at_start: tuple[bool, ...]
    """Whether each goal stack stood (robot contact allowed) when the call became active."""
    grasped: bool = False
    """The call's top object was in the gripper at some step."""
    stacked: bool = False
    """The call's stack formed at some step (robot contact allowed)."""


@dataclass(frozen=True)
class Handover:
    """The physics some steps into a call, every earlier call's stack standing."""

    call: int
    """Index of the active call (from 0)."""
    steps_in: int
    """Steps the call had run (0: the switch itself)."""
    physics: np.ndarray
    """The physics state at that step (a ``start_state`` reset option)."""


@dataclass(frozen=True)
class ProgramResult:
    success: bool
    """All goal stacks hold at the end."""
    calls_succeeded: tuple[bool, ...]
    """Whether each call's own sub-task succeeded while it was active."""
    steps: int
    failure: str = ""
    """``call K: KIND`` (K from 1, KIND one of :data:`FAILURE_KINDS`) for a failed episode."""
    handovers: tuple[Handover, ...] = ()
    """The states ``run_program(record=...)`` asked for."""


def classify_failure(traces: list[CallTrace], standing: tuple[bool, ...],
                     held: tuple[bool, ...]) -> str:
    """Name the first call that went wrong and how; "" when every goal stack holds.

    ``traces``: one a turn, in order (a call repeated by a dispatcher with retries has
    several: only its last counts, the earlier ones were repaired or retried); ``standing``:
    whether each goal stack stands at the end, robot contact allowed; ``held``: whether it
    holds by the benchmark's criterion (no robot contact). A turn of call K ran from its start
    to the next turn's (or the end): it ``knocked-over`` a stack an earlier turn built that
    stood at its start and not at its end, unless a later turn of that call rebuilt it to
    the end; otherwise, if its own stack does not stand at its end, it ``fell-off`` (formed,
    then lost), was ``not-stacked`` (grasped, never formed: a time-out) or
    ``never-grasped``. All standing but not all held: the last turn's call
    ``not-released``.
    """
    if all(held):
        return ""
    ends = [t.held_at_start for t in traces[1:]] + [standing]
    for i, (trace, end) in enumerate(zip(traces, ends, strict=True)):
        k, later = trace.call, {t.call for t in traces[i + 1:]}
        if k in later:
            continue
        built = {t.call for t in traces[:i]} - {k}
        if any(trace.held_at_start[j] and not end[j] and (j not in later or not standing[j])
               for j in built):
            return f"call {k + 1}: knocked-over"
        if not end[k]:
            kind = ("fell-off" if trace.stacked else
                    "not-stacked" if trace.grasped else "never-grasped")
            return f"call {k + 1}: {kind}"
    return f"call {traces[-1].call + 1}: not-released"


def program_condition(program: Program, condition: str = "none") -> str:
    """The scene condition ``program`` runs in: four objects need ``four-objects``."""
    return "four-objects" if program.objects == 4 else condition


def make_program_env(program: Program, object_set: str, call_steps: int, *,
                     condition: str = "none", render_images: bool = True,
                     retries: int = 0) -> RGBStackingEnv:
    """An environment :func:`run_program` can run ``program`` in, ``call_steps`` a turn."""
    return RGBStackingEnv(object_set=object_set, condition=program_condition(program, condition),
                          render_images=render_images, terminate_on_success=False,
                          max_steps=call_steps * ProgramCursor(program, retries=retries).max_turns)


def goal_held(env: RGBStackingEnv, program: Program, *,
              ignore_robot: bool = False) -> tuple[bool, ...]:
    """Whether each of the program's goal stacks holds now."""
    return tuple(is_stacked(env.scene, StackTask(top, bottom), ignore_robot=ignore_robot)
                 for top, bottom in program.goal)


def run_program(env: RGBStackingEnv, policy: Teacher, program: Program, *, seed: int,
                switch: str = "success", time_limit: int = 300, retries: int = 0,
                record: tuple[int, ...] = (),
                record_calls: tuple[int, ...] | None = None) -> ProgramResult:
    """Run ``program`` with ``policy`` as its executor; the episode lasts all calls' limits.

    ``env`` must not end episodes on success and must allow ``time_limit`` steps per call.
    ``retries``: turns the dispatcher may add to repeat a call whose stack does not stand
    (:class:`ProgramCursor`); the episode then lasts at most all turns' limits and ends when
    the last call's turn ends with nothing to repeat.
    ``record``: steps into a call at which to keep the physics state (:class:`Handover`),
    where every earlier call's stack still stands: the starts a teacher can continue the
    program from; ``record_calls``: the calls (from 0) that records, every call after the first
    when ``None`` (the first call's states are the executor's own approach to its first stack).
    """
    if record_calls is None:
        record_calls = tuple(range(1, len(program.calls)))
    cursor = ProgramCursor(program, switch, time_limit, retries)
    budget = time_limit * cursor.max_turns
    if env.config.terminate_on_success or env.config.max_steps < budget:
        raise ValueError(f"program episodes need RGBStackingEnv(terminate_on_success=False, "
                         f"max_steps>={budget})")
    first = StackTask(*cursor.call.args)
    obs, info = env.reset(seed=seed, options={"task": first})
    policy.reset(first)
    succeeded = [False] * len(program.calls)
    traces = [CallTrace(0, goal_held(env, program, ignore_robot=True))]
    handovers: list[Handover] = []
    steps = 0
    for steps in range(1, budget + 1):
        if (cursor.index in record_calls and cursor.steps_in_call in record
                and all(goal_held(env, program, ignore_robot=True)[:cursor.index])):
            handovers.append(Handover(cursor.index, cursor.steps_in_call, env.scene.get_state()))
        obs, _, _, _, info = env.step(act_checked(policy, obs, steps - 1))
        task, trace = env.task, traces[-1]
        standing = goal_held(env, program, ignore_robot=True)
        trace.grasped |= env.scene.grasped_object() == task.top
        trace.stacked |= standing[cursor.index]
        succeeded[cursor.index] |= bool(info["success"])
        switched = cursor.update(bool(info["success"]), standing)
        # without retries the last call runs on to the budget (the paper's programs); with
        # them the episode ends with the last turn
        if cursor.finished and (retries or succeeded[cursor.index]):
            break
        if switched:
            traces.append(CallTrace(cursor.index, standing))
            task = env.set_task(StackTask(*cursor.call.args))
            policy.reset(task)
    held = goal_held(env, program)
    failure = classify_failure(traces, goal_held(env, program, ignore_robot=True), held)
    return ProgramResult(all(held), tuple(succeeded), steps, failure, tuple(handovers))
