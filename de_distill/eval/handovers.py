"""``de-distill handovers``: where an executor's program calls hand over to the next call.

Runs a program with a policy (say, a student) and saves the physics some steps into every
call after the first (or into the calls asked for), while every earlier stack stands: starts
from which a teacher can finish the program (``collect --starts``), so that the student learns
each call from the states its own earlier steps leave, not from idealised ones.
"""

from __future__ import annotations

from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from de_distill.dispatcher.programs import PROGRAM_OBJECTS, check_switch, make_program
from de_distill.locking import writes_output
from de_distill.parallel import make_pool
from de_distill.sim.objects import check_object_set
from de_distill.sim.starts import EpisodeStart, save_starts
from de_distill.teachers import make_teacher
from de_distill.teachers.program_rollout import make_program_env, program_condition, run_program


@dataclass
class HandoverConfig:
    """What ``handovers`` runs and keeps."""

    policy: str
    """The executor whose handovers to record (any teacher spec, e.g. ``checkpoint:RUN/best``)."""
    out: str
    """The starts file to write (``.npz``)."""
    program: str = "triple-stack"
    """Program to run, over the objects the program benchmark uses."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets; episode ``i`` uses ``sets[i % len(sets)]``."""
    episodes: int = 100
    """Program episodes to run."""
    seed: int = 200_000
    """Episode ``i`` uses seed ``seed + i`` (keep it apart from the evaluation seeds)."""
    switch: str = "success"
    """The rule that moves the program to its next call."""
    at: tuple[int, ...] = (0, 10, 20)
    """Steps into each recorded call at which to keep the state."""
    calls: tuple[int, ...] = ()
    """Calls (from 1) whose states to keep; empty: every call after the first. Call 1's states
    are the policy's own approach to its first stack (a teacher finishing them is DAgger on
    the first call)."""
    call_steps: int = 300
    """Time limit per call."""
    workers: int = 2
    """Rollout processes."""

    def validate(self) -> None:
        calls = len(make_program(self.program, PROGRAM_OBJECTS[self.program]).calls)
        check_switch(self.switch)
        for s in self.sets:
            check_object_set(s)
        if self.episodes < 1:
            raise ValueError("--episodes must be at least 1")
        if not self.at or min(self.at) < 0 or max(self.at) >= self.call_steps:
            raise ValueError(f"--at takes steps into a call from 0 to {self.call_steps - 1}, "
                             f"got {list(self.at)}")
        if self.calls and (min(self.calls) < 1 or max(self.calls) > calls):
            raise ValueError(f"--calls takes calls of {self.program} from 1 to {calls}, "
                             f"got {list(self.calls)}")
        make_teacher(self.policy)


def _run_episodes(cfg: HandoverConfig, object_set: str, seeds: list[int]) -> list[EpisodeStart]:
    import torch

    torch.set_num_threads(1)  # batch-1 inference: more threads only contend with rendering
    program = make_program(cfg.program, PROGRAM_OBJECTS[cfg.program])
    env = make_program_env(program, object_set, cfg.call_steps,
                           render_images=cfg.policy != "scripted")
    policy = make_teacher(cfg.policy)
    policy.bind(env)
    starts = []
    for seed in seeds:
        result = run_program(env, policy, program, seed=seed, switch=cfg.switch,
                             time_limit=cfg.call_steps, record=tuple(cfg.at),
                             record_calls=tuple(c - 1 for c in cfg.calls) or None)
        for h in result.handovers:
            top, bottom = program.calls[h.call].args
            keep = tuple(f"{a}-on-{b}" for a, b in program.goal[:h.call])
            starts.append(EpisodeStart(seed, object_set, f"{top}-on-{bottom}", keep, h.physics))
    env.close()
    return starts


@writes_output("handovers", lambda cfg, *_, **__: cfg.out)
def record_handovers(cfg: HandoverConfig, progress: bool = True) -> Path:
    """Run ``cfg.episodes`` program episodes and save their handover states to ``cfg.out``."""
    cfg.validate()
    if Path(cfg.out).exists():
        raise FileExistsError(f"{cfg.out} already exists; choose a new --out")
    per_set: dict[str, list[int]] = {}
    for i in range(cfg.episodes):
        per_set.setdefault(cfg.sets[i % len(cfg.sets)], []).append(cfg.seed + i)
    size = max(1, min(5, cfg.episodes // (2 * cfg.workers)))  # every worker busy, few reloads
    chunks = [(s, seeds[j:j + size]) for s, seeds in per_set.items()
              for j in range(0, len(seeds), size)]
    found: dict[tuple[str, int], list[EpisodeStart]] = {}
    with make_pool(cfg.workers, "") as pool, tqdm(total=cfg.episodes, desc="handovers",
                                                    unit="ep", disable=not progress) as bar:
        futures = {pool.submit(_run_episodes, cfg, s, seeds): (s, seeds) for s, seeds in chunks}
        for future in as_completed(futures):
            object_set, seeds = futures[future]
            found[object_set, seeds[0]] = future.result()
            bar.update(len(seeds))
    starts = [start for key in sorted(found, key=lambda k: k[1]) for start in found[key]]
    if not starts:
        raise RuntimeError(f"no handovers in {cfg.episodes} episodes: no recorded call was "
                           "reached with every earlier stack standing")
    return save_starts(cfg.out, starts, program_condition(
        make_program(cfg.program, PROGRAM_OBJECTS[cfg.program])))
