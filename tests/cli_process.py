"""The ``de-distill`` command as a child process for the tests that kill, limit or race a run.

The child is forked by the test worker's fork server (:func:`de_distill.parallel.child_context`:
LeRobot and MuJoCo already imported, no threads, no GL context) and runs the same
:func:`de_distill.cli.main` a user's ``de-distill`` runs, in a session of its own, with the
caller's environment and working directory: what the tests kill or limit is the command
itself, without each run importing LeRobot afresh. Tests of a fresh interpreter (entry points,
plug-ins, checkpoints read elsewhere) start one with ``subprocess`` instead.
"""

from __future__ import annotations

import os
import resource
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from de_distill.parallel import child_context, die_with_parent


class CliRun:
    """``de-distill ARGS`` running in a child process; ``stderr_to`` keeps its standard error
    (else discarded, as is its standard output); ``max_file_bytes`` > 0 caps the size of
    every file it or its children write (a full disk: writes past it fail with EFBIG)."""

    def __init__(self, args: Sequence[str], *, stderr_to: Path | None = None,
                 max_file_bytes: int = 0) -> None:
        self.stderr_to = stderr_to
        self._proc = child_context().Process(
            target=_run, name="de-distill", args=(
                list(args), dict(os.environ), os.getcwd(), str(stderr_to or ""),
                max_file_bytes, os.getpid()))
        self._proc.start()
        self.pid: int = self._proc.pid
        """Its pid, which is also its session's and process group's id."""

    def poll(self) -> int | None:
        """Its exit status (negative: killed by that signal), or None while it runs."""
        return self._proc.exitcode

    def wait(self, timeout: float = 300) -> int:
        """Wait until it exits and return its exit status."""
        self._proc.join(timeout)
        if self._proc.exitcode is None:
            os.killpg(self.pid, signal.SIGKILL)
            self._proc.join()
            raise TimeoutError(f"de-distill did not finish within {timeout} s")
        return self._proc.exitcode

    def stderr(self) -> str:
        """What it wrote to standard error (``stderr_to`` must be given)."""
        assert self.stderr_to is not None
        return self.stderr_to.read_text()


def run_cli(args: Sequence[str], stderr_to: Path, max_file_bytes: int = 0) -> CliRun:
    """Run ``de-distill ARGS`` to its end; the finished :class:`CliRun`."""
    run = CliRun(args, stderr_to=stderr_to, max_file_bytes=max_file_bytes)
    run.wait()
    return run


def _run(args: list[str], env: dict[str, str], cwd: str, stderr_to: str, max_file_bytes: int,
         caller: int) -> None:
    """In the child: become a command started from ``caller``, then run it."""
    os.setsid()  # its own session and process group, as subprocess's start_new_session
    die_with_parent(caller)
    os.environ.clear()
    os.environ.update(env)
    os.chdir(cwd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(os.open(stderr_to, os.O_WRONLY | os.O_CREAT | os.O_TRUNC) if stderr_to else devnull,
            2)
    if max_file_bytes:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (max_file_bytes, max_file_bytes))
    from de_distill.cli import main

    sys.exit(main(args))  # multiprocessing flushes the standard streams and exits with it
