"""One writer per output: an exclusive OS lock on ``OUT.lock`` for as long as a run writes OUT.

The lock is ``fcntl.flock`` on a file beside the output, so the kernel drops it when its
holder dies, however it dies: a killed run never leaves a stale lock. The file records the
holder's pid, command and start time for the one line a refused run prints. Child processes
do not inherit it (the descriptor is close-on-exec), so an orphaned worker cannot hold it;
they die with their parent instead (:func:`de_distill.parallel.die_with_parent`).
"""

from __future__ import annotations

import fcntl
import functools
import json
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


class OutputBusyError(FileExistsError):
    """Another live run holds the lock of the output."""


def lock_path(out: str | Path) -> Path:
    out = Path(out).absolute()
    return out.with_name(out.name + ".lock")


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"pid {info['pid']}, `{info['command']}`, started {info['started']}"
    except (ValueError, KeyError, OSError):
        return "a process that is still starting"


def _acquire(path: Path, out: str | Path, command: str) -> int:
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise OutputBusyError(f"{out} is being written by another run ({holder}); wait for "
                                  "it to end or choose another --out") from None
        try:  # the last holder may have removed the file between our open and our lock
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps({"pid": os.getpid(), "command": f"de-distill {command}",
                              "started": time.strftime("%Y-%m-%d %H:%M:%S")}).encode(), 0)
    return fd


@contextmanager
def output_lock(out: str | Path, command: str) -> Iterator[None]:
    """Hold ``OUT.lock`` while the block writes ``out``; refuse at once if a run holds it.
    In a ``torchrun`` job rank 0 holds it for the whole job (the other ranks write nothing)."""
    if os.environ.get("RANK", "0") != "0":
        yield
        return
    path = lock_path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = _acquire(path, out, command)
    try:
        yield
    finally:
        path.unlink(missing_ok=True)  # still locked: a waiting opener sees the inode change
        os.close(fd)


def writes_output(command: str, out_of: Callable[..., str | Path]):
    """Decorate a command's library entry point: hold the lock of ``out_of(*args)`` for the
    whole call, so that every check of what the output already holds is made under it."""
    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def locked(*args: Any, **kwargs: Any) -> Any:
            with output_lock(out_of(*args, **kwargs), command):
                return fn(*args, **kwargs)
        return locked
    return decorate
