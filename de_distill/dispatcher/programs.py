"""Dispatcher programs: one executor called several times in sequence with new arguments."""

from __future__ import annotations

from dataclasses import dataclass

from de_distill.dispatcher.parsing import ExecutorCall

SWITCH_RULES: tuple[str, ...] = ("success", "time")
"""When a program moves to its next call: on the sub-task's success signal, or on a time limit."""
PROGRAM_STEPS = 300
"""Default time limit per executor call in program episodes."""


@dataclass(frozen=True)
class Program:
    """A sequence of executor calls and the final configuration that counts as success."""

    name: str
    """Program name, e.g. ``two-towers``."""
    calls: tuple[ExecutorCall, ...]
    """Executor calls, in order; each builds one stack, and all of them must hold at the end."""

    @property
    def goal(self) -> tuple[tuple[str, str], ...]:
        """(top, bottom) stacks that must all hold at the end: one per call."""
        return tuple(call.args for call in self.calls)

    @property
    def objects(self) -> int:
        """How many different objects the program names (4 needs the four-objects scene)."""
        return len({name for call in self.calls for name in call.args})


def two_towers(a: str, b: str, c: str, d: str) -> Program:
    """Four objects: stack a on b, then c on d."""
    return Program("two-towers", (ExecutorCall("stack", (a, b)), ExecutorCall("stack", (c, d))))


def triple_stack(a: str, b: str, c: str) -> Program:
    """Three objects: stack a on b, then c on a."""
    return Program("triple-stack", (ExecutorCall("stack", (a, b)), ExecutorCall("stack", (c, a))))


def four_stack(a: str, b: str, c: str, d: str) -> Program:
    """Four objects, one tower: stack a on b, then c on a, then d on c."""
    return Program("four-stack", (ExecutorCall("stack", (a, b)), ExecutorCall("stack", (c, a)),
                                  ExecutorCall("stack", (d, c))))


PROGRAMS = {"two-towers": (two_towers, 4), "triple-stack": (triple_stack, 3),
            "four-stack": (four_stack, 4)}
"""Program builders by name, with the number of objects each takes."""
PROGRAM_OBJECTS = {"two-towers": ("red", "blue", "green", "magenta"),
                   "triple-stack": ("red", "blue", "green"),
                   "four-stack": ("red", "blue", "green", "magenta")}
"""Objects each program is evaluated with (four objects need the four-objects scene)."""


def check_program(name: str) -> str:
    """``name`` if it names a program, else a ValueError listing them."""
    if name not in PROGRAMS:
        raise ValueError(f"unknown program {name!r}; choose from {', '.join(PROGRAMS)}")
    return name


def check_switch(switch: str) -> str:
    """``switch`` if it is a switch rule, else a ValueError listing them."""
    if switch not in SWITCH_RULES:
        raise ValueError(f"unknown switch rule {switch!r}; choose from {', '.join(SWITCH_RULES)}")
    return switch


def program_calls(name: str) -> int:
    """How many executor calls program ``name`` makes."""
    build, n = PROGRAMS[check_program(name)]
    return len(build(*(f"object{i}" for i in range(n))).calls)


def make_program(name: str, objects: tuple[str, ...]) -> Program:
    """The program ``name`` over ``objects`` (as many different ones as it takes)."""
    build, n = PROGRAMS[check_program(name)]
    if len(objects) != n or len(set(objects)) != n:
        raise ValueError(f"program {name!r} takes {n} different objects, got {list(objects)}")
    return build(*objects)


class ProgramCursor:
    """Tracks which call of a program is active and decides when to move on.

    With ``retries``, a dispatcher that checks its work: when a call's turn ends and a goal
    stack of it or an earlier call does not stand, the first such call runs again (a new turn
    of ``time_limit`` steps), at most ``retries`` times an episode; then the first later call
    whose stack does not stand is next (the program ends when none is left).
    """

    def __init__(self, program: Program, switch: str = "success", time_limit: int = 300,
                 retries: int = 0) -> None:
        if retries < 0:
            raise ValueError(f"retries {retries}: give 0 or a positive number of turns")
        self.program = program
        self.switch = check_switch(switch)
        self.time_limit = time_limit
        """Steps a call may run (with ``time``, the steps it always runs)."""
        self.retries = retries
        """Turns the dispatcher may add to repeat a call whose stack does not stand."""
        self.index = 0
        self.steps_in_call = 0
        self.repeats = 0
        """Turns added so far."""
        self.finished = False
        """The last call's turn ended and nothing was left to repeat."""

    @property
    def call(self) -> ExecutorCall:
        return self.program.calls[self.index]

    @property
    def last(self) -> bool:
        return self.index == len(self.program.calls) - 1

    @property
    def max_turns(self) -> int:
        """The most turns an episode can have: one a call, and for each retry the repeated
        call and every later one again."""
        return len(self.program.calls) * (1 + self.retries)

    def update(self, subtask_success: bool, standing: tuple[bool, ...] = ()) -> bool:
        """Count one step; return True when a call becomes active (the next, or one repeated).

        ``standing``: whether each goal stack stands now (needed with ``retries``). The last
        call's turn ends on its success under either rule, or on its time limit.
        """
        self.steps_in_call += 1
        done = self.steps_in_call >= self.time_limit or (
            (self.switch == "success" or self.last) and subtask_success)
        if not done or self.finished:
            return False
        if self.retries:
            if len(standing) != len(self.program.calls):
                raise ValueError("a cursor with retries needs standing: whether each goal "
                                 "stack stands now")
            broken = [k for k in range(self.index + 1) if not standing[k]]
            if broken and self.repeats < self.retries:
                self.repeats += 1
                return self._activate(broken[0])
            later = [k for k in range(self.index + 1, len(standing)) if not standing[k]]
            if later:
                return self._activate(later[0])
        elif not self.last:
            return self._activate(self.index + 1)
        self.finished = True
        return False

    def _activate(self, index: int) -> bool:
        self.index, self.steps_in_call = index, 0
        return True
