"""What the study benches share: one student behaviour-cloned at the demo's batch and
schedule, without in-run checks (the bench's sweep evaluates it), resuming what its run
directory holds. Imported by the bench scripts, which run with ``bench/`` on the path."""

from __future__ import annotations

from pathlib import Path

from de_distill.distill.bc import TrainConfig, train
from de_distill.eval.demo import DemoConfig


def bc_student(run: Path, dataset: Path, arch: str, steps: int) -> str:
    """Behaviour-clone one student into ``run``; its spec for the sweep (``last/``)."""
    train(TrainConfig(dataset=str(dataset), out=str(run), arch=arch, steps=steps,
                      batch_size=DemoConfig.batch_size, eval_every=0, final_eval=False,
                      resume=(run / "last").exists()))
    return f"checkpoint:{run / 'last'}"
