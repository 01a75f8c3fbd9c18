"""Task parsing: from a task sentence to an executor call naming the objects."""

from __future__ import annotations

import re
from dataclasses import dataclass

OBJECT_WORDS: tuple[str, ...] = ("red", "green", "blue", "yellow", "magenta")
"""Object names the dispatcher understands (the objects' colours)."""

EXECUTORS: dict[str, int] = {"stack": 2, "lift": 1}
"""Executor ids and how many objects each takes."""

_VERBS: dict[str, str] = {
    "stack": "stack", "put": "stack", "place": "stack", "set": "stack",
    "lift": "lift", "raise": "lift", "pick": "lift",
}
_RELATIONS = ("on", "onto", "upon", "atop", "top")
_FILLER = frozenset({
    "the", "a", "an", "object", "one", "cube", "block", "thing", "piece", "please", "up", "of",
    "to", "it", "and", "then",
})


class TaskParseError(ValueError):
    """A task sentence the dispatcher does not understand."""


@dataclass(frozen=True)
class ExecutorCall:
    """The dispatcher's message to an executor: ``ExId, arg_1, ..., arg_n``."""

    executor: str
    """Executor id, e.g. ``"stack"``."""
    args: tuple[str, ...]
    """Objects the executor acts on, in its argument order (``stack``: top, bottom)."""

    @property
    def text(self) -> str:
        """Canonical task sentence, e.g. ``stack red on blue``."""
        if self.executor == "stack":
            return f"stack {self.args[0]} on {self.args[1]}"
        return f"{self.executor} {' '.join(self.args)}"


def _vocabulary() -> str:
    return (f"verbs {', '.join(sorted(_VERBS))}; objects {', '.join(OBJECT_WORDS)}; "
            f"relations {', '.join(_RELATIONS)}")


def parse_task(text: str) -> ExecutorCall:
    """Parse e.g. "stack red on blue", "Put the green object onto the red one", "lift blue"."""
    words = re.findall(r"[a-z]+", text.lower())
    unknown = [w for w in words if w not in _VERBS and w not in OBJECT_WORDS
               and w not in _RELATIONS and w not in _FILLER]
    if unknown:
        raise TaskParseError(
            f"cannot parse task {text!r}: unknown word(s) {', '.join(unknown)}; "
            f"understood: {_vocabulary()}"
        )
    verbs = [_VERBS[w] for w in words if w in _VERBS]
    objects = [w for w in words if w in OBJECT_WORDS]
    if len(verbs) != 1:
        raise TaskParseError(f"task {text!r} needs exactly one verb; understood: {_vocabulary()}")
    executor = verbs[0]
    if len(objects) != EXECUTORS[executor]:
        raise TaskParseError(
            f"task {text!r}: '{executor}' takes {EXECUTORS[executor]} object(s), "
            f"found {len(objects)}; objects are {', '.join(OBJECT_WORDS)}"
        )
    if len(set(objects)) != len(objects):
        raise TaskParseError(f"task {text!r} names the same object twice")
    if executor == "stack" and not any(w in _RELATIONS for w in words):
        raise TaskParseError(f"task {text!r}: say where, e.g. 'stack red on blue'")
    return ExecutorCall(executor, tuple(objects))
