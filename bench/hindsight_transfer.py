"""The headline experiment: a red-on-blue teacher distilled into a D/E executor.

    python bench/hindsight_transfer.py [--episodes 300] [--steps 20000] [--eval-episodes 20]

Teacher = the pretrained monolithic policy. Collect its successful red-on-blue episodes on
cubes, sets 1-5 and random training objects; render mask+edge; behaviour-clone the D/E
executor and, on the same episodes (RGB), a monolithic student; evaluate teacher and both
students on all six colour pairs on cubes and sets 1-5. Prints one JSON object (the table
of every cell) and a one-line summary of the targets.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import is_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.distill.bc import TrainConfig, train
from de_distill.eval.report import markdown_table, write_results
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim.task import ALL_PAIRS

SETS = ("cubes", "set1", "set2", "set3", "set4", "set5")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--teacher", default="pretrained")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--sets", default=",".join(SETS))
    parser.add_argument("--work", default="outputs/hindsight_transfer")
    args = parser.parse_args()
    sets = tuple(args.sets.split(","))
    work = Path(args.work)
    start = time.time()
    episodes = work / "teacher_rgb"
    if not is_dataset(episodes):
        collect(CollectConfig(out=str(episodes), teacher=args.teacher, sets=(*sets, "train"),
                              episodes=args.episodes, successful_only=True, workers=2,
                              resume=True))
    views = work / "teacher_views"
    if not is_dataset(views):
        render_dataset(RenderConfig(input=str(episodes), out=str(views)))
    students = {}
    for arch, data in (("executor", views), ("monolithic", episodes)):
        run = work / arch
        if not (run / "best").exists():
            train(TrainConfig(dataset=str(data), out=str(run), arch=arch, steps=args.steps,
                              eval_every=max(args.steps // 4, 1), eval_episodes=5,
                              resume=(run / "last").exists()))
        students[arch] = f"checkpoint:{run / 'best'}"
    results = run_sweep(SweepConfig(
        policies=(args.teacher, students["executor"], students["monolithic"]), sets=sets,
        pairs=tuple(p.name for p in ALL_PAIRS), episodes=args.eval_episodes, workers=2,
        out=str(work / "eval")))
    write_results(work, results)
    table = markdown_table(results)
    rate = {(c.policy, c.object_set, c.pair): c.rate for c in results}
    de, teacher = students["executor"], args.teacher
    unseen = [p.name for p in ALL_PAIRS if p.name != "red-on-blue"]
    sets15 = [s for s in sets if s != "cubes"]
    summary = {
        "de_red_on_blue_over_teacher": {s: rate[(de, s, "red-on-blue")] /
                                        max(rate[(teacher, s, "red-on-blue")], 1e-9)
                                        for s in sets},
        "de_cubes_min_pair": min(rate[(de, "cubes", p.name)] for p in ALL_PAIRS)
        if "cubes" in sets else None,
        "de_sets_1_5_unseen_mean": sum(rate[(de, s, p)] for s in sets15 for p in unseen) /
        max(len(sets15) * len(unseen), 1),
        "wall_min": round((time.time() - start) / 60, 1),
    }
    print(table)
    print(json.dumps({"cells": [c.to_dict() for c in results], "summary": summary}))
    print(f"hindsight transfer: D/E cubes min pair {summary['de_cubes_min_pair']}, sets 1-5 "
          f"unseen mean {summary['de_sets_1_5_unseen_mean']:.0%}, {summary['wall_min']} min")


if __name__ == "__main__":
    main()
