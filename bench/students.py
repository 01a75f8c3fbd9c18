"""What the study benches share: one student behaviour-cloned at the demo's batch and
schedule, without in-run checks (the bench's sweep evaluates it), resuming what its run
directory holds; the flags of the single-stack benches. Imported by the bench scripts, which
run with ``bench/`` on the path."""

from __future__ import annotations

import argparse
from pathlib import Path

from de_distill.distill.bc import TrainConfig, train
from de_distill.eval.demo import DemoConfig


def bc_student(run: Path, dataset: Path, arch: str, steps: int) -> str:
    """Behaviour-clone one student into ``run``; its spec for the sweep (``last/``)."""
    train(TrainConfig(dataset=str(dataset), out=str(run), arch=arch, steps=steps,
                      batch_size=DemoConfig.batch_size, eval_every=0, final_eval=False,
                      resume=(run / "last").exists()))
    return f"checkpoint:{run / 'last'}"


def add_single_stack_flags(parser: argparse.ArgumentParser) -> None:
    """The single-stack benches' flags (``single_stack_failures``, ``release_poses``): the
    policies, the task, the sets and the episodes of a cell, alike so that they measure the
    same cells."""
    parser.add_argument("--policy", action="append", required=True, help="repeatable")
    parser.add_argument("--task", default="red-on-blue")
    parser.add_argument("--sets", default="set1,set2,set3")
    parser.add_argument("--episodes", type=int, default=30)
