"""Dispatcher programs: one executor called several times in sequence with new arguments."""

from __future__ import annotations

from dataclasses import dataclass

from de_distill.dispatcher.parsing import ExecutorCall

SWITCH_RULES: tuple[str, ...] = ("success", "time")
"""When a program moves to its next call: on the sub-task's success signal, or on a time limit."""


@dataclass(frozen=True)
class Program:
    """A sequence of executor calls and the final configuration that counts as success."""

    name: str
    """Program name, e.g. ``two-towers``."""
    calls: tuple[ExecutorCall, ...]
    """Executor calls, in order."""
    goal: tuple[tuple[str, str], ...]
    """(top, bottom) stacks that must all hold at the end."""


def two_towers(a: str, b: str, c: str, d: str) -> Program:
    """Four objects: stack a on b, then c on d."""
    return Program("two-towers", (ExecutorCall("stack", (a, b)), ExecutorCall("stack", (c, d))),
                   ((a, b), (c, d)))


def triple_stack(a: str, b: str, c: str) -> Program:
    """Three objects: stack a on b, then c on a."""
    return Program("triple-stack", (ExecutorCall("stack", (a, b)), ExecutorCall("stack", (c, a))),
                   ((a, b), (c, a)))


PROGRAMS = {"two-towers": (two_towers, 4), "triple-stack": (triple_stack, 3)}
"""Program builders by name, with the number of objects each takes."""


def make_program(name: str, objects: tuple[str, ...]) -> Program:
    if name not in PROGRAMS:
        raise ValueError(f"unknown program {name!r}; choose from {', '.join(PROGRAMS)}")
    build, n = PROGRAMS[name]
    if len(objects) != n or len(set(objects)) != n:
        raise ValueError(f"program {name!r} takes {n} different objects, got {list(objects)}")
    return build(*objects)


class ProgramCursor:
    """Tracks which call of a program is active and decides when to move on."""

    def __init__(self, program: Program, switch: str = "success", time_limit: int = 300) -> None:
        if switch not in SWITCH_RULES:
            raise ValueError(
                f"unknown switch rule {switch!r}; choose from {', '.join(SWITCH_RULES)}")
        self.program = program
        self.switch = switch
        self.time_limit = time_limit
        """Steps a call may run (with ``time``, the steps it always runs)."""
        self.index = 0
        self.steps_in_call = 0

    @property
    def call(self) -> ExecutorCall:
        return self.program.calls[self.index]

    @property
    def last(self) -> bool:
        return self.index == len(self.program.calls) - 1

    def update(self, subtask_success: bool) -> bool:
        """Count one step; return True when the next call becomes active."""
        self.steps_in_call += 1
        done = self.steps_in_call >= self.time_limit or (
            self.switch == "success" and subtask_success)
        if done and not self.last:
            self.index += 1
            self.steps_in_call = 0
            return True
        return False
