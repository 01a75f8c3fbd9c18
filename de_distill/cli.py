"""The ``de-distill`` command: parses flags (``cli_parser``) and calls the library (no logic
of its own)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from de_distill.cli_parser import EXAMPLES, build_parser
from de_distill.parallel import start_fork_server
from de_distill.sim.objects import MissingMeshesError

__all__ = ["EXAMPLES", "build_parser", "main"]


def _config(cls: type, args: argparse.Namespace, **given):
    """``cls`` from the flags named as its fields (paths as strings; a flag left at None keeps
    the field's default), then ``given``."""
    values = {}
    for field in dataclasses.fields(cls):
        value = getattr(args, field.name, None)
        if value is not None:
            values[field.name] = str(value) if isinstance(value, Path) else value
    return cls(**(values | given))


def _demo(args: argparse.Namespace) -> str:
    start_fork_server()
    from de_distill.eval.demo import DemoConfig, run_demo

    table = run_demo(_config(DemoConfig, args))
    return f"\n{table}\nreport: {args.out / 'report.md'}"


def _collect(args: argparse.Namespace) -> str:
    if not args.ray:
        start_fork_server()
    from de_distill.datasets.collect import CollectConfig, collect

    return f"dataset: {collect(_config(CollectConfig, args, use_videos=not args.images))}"


def _handovers(args: argparse.Namespace) -> str:
    start_fork_server()
    from de_distill.eval.handovers import HandoverConfig, record_handovers

    return f"starts: {record_handovers(_config(HandoverConfig, args))}"


def _render(args: argparse.Namespace) -> str:
    start_fork_server()  # the dataset writer's process
    from de_distill.datasets.render import RenderConfig, render_dataset

    return f"dataset: {render_dataset(_config(RenderConfig, args, task=args.task or ''))}"


def _train(args: argparse.Namespace) -> str:
    from de_distill.distill.bc import TrainConfig, train

    first, *more = args.dataset
    run = train(_config(TrainConfig, args, dataset=str(first),
                        more_datasets=tuple(map(str, more)),
                        dataset_weights=tuple(args.dataset_weights)))
    return f"run: {run} (best policy in {run / 'best'})"


def _finetune(args: argparse.Namespace) -> str:
    if args.algo == "ppo" and args.programs:
        raise ValueError("--program works with --algo self-imitation only")
    start_fork_server()  # the vector environments' workers
    if args.algo == "ppo":
        from de_distill.distill.ppo import FinetuneConfig, finetune

        run = finetune(_config(FinetuneConfig, args))
    else:
        from de_distill.distill.self_imitation import SelfImitationConfig, self_imitate

        anchors = tuple(map(str, args.dataset or ()))
        run = self_imitate(_config(SelfImitationConfig, args, steps=args.round_steps,
                                   dataset=anchors))
    return f"run: {run} (best policy in {run / 'best'})"


def _publish(args: argparse.Namespace) -> str:
    from de_distill.datasets.publish import publish

    card = publish(args.dataset, args.repo_id, dry_run=args.dry_run, private=args.private)
    if args.dry_run:
        return (f"{card}\ndry run: nothing written or uploaded; the card above would go to "
                f"{args.dataset / 'README.md'} and {args.repo_id} on the hub")
    return f"card: {args.dataset / 'README.md'}; pushed to {args.repo_id}"


def _merge(args: argparse.Namespace) -> str:
    from de_distill.datasets.merge import MergeConfig, merge

    cfg = MergeConfig(tuple(map(str, args.inputs)), str(args.out), drop=args.drop)
    return f"dataset: {merge(cfg)}"


def _export(args: argparse.Namespace) -> str:
    from de_distill.datasets.hdf5 import export_hdf5

    return f"hdf5: {export_hdf5(args.dataset, args.out)}"


def _import(args: argparse.Namespace) -> str:
    from de_distill.datasets.hdf5 import import_hdf5

    return f"dataset: {import_hdf5(args.file, args.out, use_videos=args.videos)}"


def _evaluate(args: argparse.Namespace) -> str:
    if not args.ray:
        start_fork_server()
    from de_distill.eval.evaluate import evaluate
    from de_distill.eval.report import markdown_table
    from de_distill.eval.sweep import SweepConfig

    out = args.out or Path("outputs/eval")
    cfg = _config(SweepConfig, args, policies=tuple(args.policy or ["scripted"]), out=str(out))
    start = time.time()
    results = evaluate(cfg, args.videos)
    return (f"\nsuccess per set and pair ({args.episodes} episodes per cell, "
            f"{time.time() - start:.0f} s; results in {out})\n{markdown_table(results)}")


def _migrate(args: argparse.Namespace) -> str:
    from de_distill.distill.checkpoints import migrate_checkpoint

    return "\n".join(f"processors written: {migrate_checkpoint(path)}"
                     for path in args.checkpoints)


COMMANDS: dict[str, Callable[[argparse.Namespace], str]] = {
    "demo": _demo, "collect": _collect, "render": _render, "train": _train,
    "handovers": _handovers,
    "finetune": _finetune, "merge": _merge, "publish": _publish, "export": _export,
    "import": _import,
    "migrate": _migrate, "eval": _evaluate}
"""What each command runs; each returns the lines it prints."""


def main(argv: Sequence[str] | None = None) -> int:
    from de_distill.teachers.rollout import PolicyError

    args = build_parser().parse_args(argv)
    try:
        print(COMMANDS[args.command](args))
        return 0
    except KeyboardInterrupt:
        print(f"de-distill {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        from de_distill.datasets.reading import disk_error

        full = disk_error(exc)
        if full is not None:
            again = "again with --resume" if args.command == "collect" else "again"
            print(f"de-distill {args.command}: error: no room to write the output "
                  f"({full.strerror or full}); free disk space and run {again} "
                  "(inputs and finished outputs are untouched)", file=sys.stderr)
            return 1
        if isinstance(exc, (MissingMeshesError, ValueError, FileExistsError,
                            FileNotFoundError)):
            print(f"de-distill {args.command}: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, (PolicyError, RuntimeError, OSError)):
            print(f"de-distill {args.command}: error: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    sys.exit(main())
