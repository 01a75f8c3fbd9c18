"""One-line errors inside LeRobot's own commands.

de-distill's input checks raise ``ValueError`` (and ``FileNotFoundError``) with a message
that names the problem and the fix. Raised inside ``lerobot-train`` or ``lerobot-eval`` (our
policy built from a dataset, our env made from ``--env.*`` flags, both while LeRobot parses
or builds), they would end in a LeRobot traceback; the plug-ins install this hook, which
prints such an error as one line. Every other exception keeps Python's traceback.
"""

from __future__ import annotations

import sys
import traceback
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
INPUT_ERRORS = (ValueError, FileNotFoundError)


def input_error(exc: BaseException | None) -> BaseException | None:
    """The de-distill input error that ``exc`` is, or was raised from or during (its
    ``__cause__`` / ``__context__`` chain); ``None`` if there is none."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        frames = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ else []
        if isinstance(exc, INPUT_ERRORS) and frames and \
                Path(frames[-1].filename).resolve().is_relative_to(PACKAGE):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def install_one_line_errors() -> None:
    """Make the process print de-distill's input errors as ``PROGRAM: error: MESSAGE`` (exit
    status 1, as for any uncaught exception); idempotent."""
    previous = sys.excepthook
    if getattr(previous, "one_line_errors", False):
        return

    def hook(kind, exc, tb) -> None:
        ours = input_error(exc)
        if ours is None:
            previous(kind, exc, tb)
        else:
            print(f"{Path(sys.argv[0]).name}: error: {ours}", file=sys.stderr)

    hook.one_line_errors = True
    sys.excepthook = hook
