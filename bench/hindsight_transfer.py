"""The headline experiment: a red-on-blue teacher distilled into a D/E executor.

    python bench/hindsight_transfer.py [--episodes 400] [--steps 6000] [--dagger-rounds 0]
        [--monolithic-steps 3000] [--eval-episodes 10]

Teacher = the pretrained monolithic policy. Collect its successful red-on-blue episodes on
cubes, sets 1-5 and random training objects; render mask+edge; behaviour-clone the D/E
executor (optionally then DAgger rounds: the *teacher* relabels the executor's own red-on-blue
rollouts) and, on the same episodes (RGB), a monolithic student; evaluate teacher and both
students on all six colour pairs on cubes and sets 1-5 (results, heatmaps and a comparison
plot in WORK). Prints one JSON object (every cell) and a one-line summary of the targets.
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
from de_distill.eval.report import comparison_plot, heatmaps, markdown_table, write_results
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim.task import ALL_PAIRS

SETS = ("cubes", "set1", "set2", "set3", "set4", "set5")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--teacher", default="pretrained")
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--steps", type=int, default=6000, help="executor BC steps")
    parser.add_argument("--dagger-rounds", type=int, default=0,
                        help="executor DAgger rounds (20 episodes, 1000 steps each)")
    parser.add_argument("--monolithic-steps", type=int, default=3000,
                        help="monolithic student BC steps (the baseline; fewer to fit the budget)")
    parser.add_argument("--train-eval-episodes", type=int, default=4,
                        help="episodes per set of the two in-training evaluations")
    parser.add_argument("--eval-episodes", type=int, default=10)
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
    steps = {"executor": args.steps, "monolithic": args.monolithic_steps}
    for arch, data in (("executor", views), ("monolithic", episodes)):
        run = work / arch
        rounds = args.dagger_rounds if arch == "executor" else 0
        train(TrainConfig(dataset=str(data), out=str(run), arch=arch, steps=steps[arch],
                          eval_every=max(steps[arch] // 2, 1),
                          eval_episodes=args.train_eval_episodes, dagger_rounds=rounds,
                          dagger_episodes=20, resume=(run / "last").exists()))
        students[arch] = f"checkpoint:{run / 'best'}"
    results = run_sweep(SweepConfig(
        policies=(args.teacher, students["executor"], students["monolithic"]), sets=sets,
        pairs=tuple(p.name for p in ALL_PAIRS), episodes=args.eval_episodes, workers=2,
        out=str(work / "eval")))
    write_results(work, results)
    heatmaps(work, results)
    comparison_plot(work, results)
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
