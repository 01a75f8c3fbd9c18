"""Worker pools for collection and evaluation: local processes, or Ray actors; and the one
multiprocessing context every local child process comes from.

Both pools hand back ``concurrent.futures.Future`` objects, so callers wait on them the same
way. On Ray each worker is a long-lived actor (its own process, environment and teacher,
cached between calls); an actor that dies is restarted and its call retried, so a killed
worker redoes the episode it had in flight.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import select
import signal
import threading
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from types import ModuleType
from typing import Any

PRELOAD = ("de_distill.fork_server_guard", "mujoco", "lerobot.datasets.lerobot_dataset")
"""What the fork server imports once, so that each child starts without importing it again
(LeRobot's dataset module pulls in torch, torchvision, transformers and pandas); the guard
first, so the server dies with its client."""

CLIENT_VARIABLE = "DE_DISTILL_FORK_SERVER_CLIENT"
"""The pid of the process that starts the fork server, handed to the server's guard."""


def child_context() -> mp.context.BaseContext:
    """The multiprocessing context of every local child process: a fork server, started on
    first use from a fresh interpreter with :data:`PRELOAD` imported (no threads, no GL
    context in it), forks each child, so children are as clean as spawned ones and start
    in a fraction of the time."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(PRELOAD))
    os.environ[CLIENT_VARIABLE] = str(os.getpid())  # read by the server when it starts
    return ctx


def start_fork_server() -> None:
    """Start :func:`child_context`'s fork server now instead of at the first child: its
    imports of :data:`PRELOAD` then run on another core while the caller does its own,
    rather than after them."""
    from multiprocessing import forkserver

    child_context()
    forkserver.ensure_running()


def die_with_parent(parent: int) -> None:
    """Call first in a child process: it SIGKILLs itself as soon as process ``parent`` exits,
    however ``parent`` dies, so no worker outlives a killed run and writes beside the next
    one; a child whose parent is already gone exits at once. The watch is on ``parent``
    itself, not on whoever forked the child (:func:`child_context`'s fork server outlives its
    clients while any child holds its pipe). A no-op in ``parent`` itself (gymnasium's
    vector env also calls its workers' factory there)."""
    if os.getpid() == parent:
        return
    try:
        pidfd = os.pidfd_open(parent)
    except ProcessLookupError:
        os._exit(1)
    threading.Thread(target=_kill_self_when_readable, args=(pidfd,), daemon=True,
                     name="die-with-parent").start()


def _kill_self_when_readable(fd: int) -> None:
    select.select([fd], [], [])  # a pidfd turns readable when its process has exited
    os.kill(os.getpid(), signal.SIGKILL)


def init_ray(address: str, workers: int) -> ModuleType:
    """Ray, connected to ``address`` or to a cluster started here with ``workers`` CPUs
    (``address == "local"``), unless it is connected already."""
    try:
        import ray
    except ImportError:  # pragma: no cover - ray is a dependency
        raise ValueError("--ray needs the ray package: pip install 'ray==2.60.0'") from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "configure_logging": False}
        if address == "local":
            ray.init(num_cpus=workers, **kwargs)
        else:
            try:
                ray.init(address=address, **kwargs)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise ValueError(f"cannot reach the Ray cluster at --ray {address}: "
                                 f"{str(exc).splitlines()[0]}; start one with "
                                 "`ray start --head` or pass --ray local") from None
    return ray


class RayPool(Executor):
    """``workers`` Ray actors behind the ``concurrent.futures.Executor`` interface.

    ``address`` is a Ray cluster address (``ray://host:10001``, ``auto``) or ``local`` for a
    cluster started here with ``workers`` CPUs. Calls go to the actor with the fewest in
    flight; results travel back through Ray's object store.
    """

    def __init__(self, address: str, workers: int) -> None:
        ray = init_ray(address, workers)
        worker = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(_Worker)
        self._ray = ray
        self.actors = [worker.remote() for _ in range(workers)]
        self._in_flight = [0] * workers

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        i = min(range(len(self.actors)), key=self._in_flight.__getitem__)
        self._in_flight[i] += 1
        future = self.actors[i].call.remote(fn, *args, **kwargs).future()

        def release(_: Future) -> None:
            self._in_flight[i] -= 1

        future.add_done_callback(release)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        for actor in self.actors:
            self._ray.kill(actor)
        self.actors = []


class _Worker:
    """A Ray actor that runs module-level functions (they cache envs and teachers)."""

    def call(self, fn: Callable, *args: Any, **kwargs: Any) -> Any:
        return fn(*args, **kwargs)


def make_pool(workers: int, ray_address: str = "") -> Executor:
    """A Ray pool when ``ray_address`` is given, else ``workers`` local processes that die
    with this one."""
    if ray_address:
        return RayPool(ray_address, workers)
    return ProcessPoolExecutor(max(1, workers), mp_context=child_context(),
                               initializer=die_with_parent, initargs=(os.getpid(),))
