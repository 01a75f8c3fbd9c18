"""The headline experiment: a red-on-blue teacher distilled into a D/E executor.

    python bench/hindsight_transfer.py [--episodes 400] [--steps 6000] [--dagger-rounds 3]
        [--dagger-episodes 40] [--monolithic-steps 3000] [--eval-episodes 10]
        [--edges auto|canny|silhouette]

Teacher = the pretrained monolithic policy. Collect its successful red-on-blue episodes on
cubes, sets 1-5 and random training objects; render mask+edge; behaviour-clone the D/E
executor; then DAgger from its best checkpoint (1000 more BC steps at lr 3e-4, then rounds in
which the *teacher* relabels the executor's own red-on-blue rollouts, 1000 steps after each);
on the same episodes (RGB), a monolithic student. Evaluate the teacher, the executor after BC,
the executor after DAgger (its last iterate: 5-episode in-run checks cannot tell the rounds
apart) and the monolithic student on all six colour pairs on cubes and sets 1-5 (results,
heatmaps and a comparison plot in WORK). The targets are read off the last executor. Every
stage resumes from what WORK holds. Prints one JSON object (every cell) and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import is_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.dispatcher.filters import AUTO_EDGES, EDGE_METHODS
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
    parser.add_argument("--dagger-rounds", type=int, default=3,
                        help="executor DAgger rounds after BC (0: none), 1000 steps each")
    parser.add_argument("--dagger-episodes", type=int, default=40,
                        help="student episodes per DAgger round")
    parser.add_argument("--monolithic-steps", type=int, default=3000,
                        help="monolithic student BC steps (the baseline; fewer to fit the "
                        "budget; 0: no monolithic student)")
    parser.add_argument("--train-eval-episodes", type=int, default=4,
                        help="episodes per set of the two in-training evaluations")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--sets", default=",".join(SETS))
    parser.add_argument("--work", default="outputs/hindsight_transfer")
    parser.add_argument("--edges", default=RenderConfig.edges,
                        choices=(*EDGE_METHODS, AUTO_EDGES),
                        help="edge channel of the executor's views (render's --edges)")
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
        render_dataset(RenderConfig(input=str(episodes), out=str(views), edges=args.edges))
    students = {}
    steps = {"executor": args.steps, "monolithic": args.monolithic_steps}
    for arch, data in (("executor", views), ("monolithic", episodes)):
        if not steps[arch]:
            continue
        run = work / arch
        train(TrainConfig(dataset=str(data), out=str(run), arch=arch, steps=steps[arch],
                          eval_every=max(steps[arch] // 2, 1),
                          eval_episodes=args.train_eval_episodes,
                          resume=(run / "last").exists()))
        students[arch] = f"checkpoint:{run / 'best'}"
    policies = [args.teacher, *students.values()]
    de = students["executor"]
    if args.dagger_rounds:
        run = work / "executor_dagger"
        train(TrainConfig(dataset=str(views), out=str(run), arch="executor", steps=1000,
                          lr=3e-4, eval_every=1000, eval_episodes=5, eval_sets=sets,
                          dagger_rounds=args.dagger_rounds, dagger_episodes=args.dagger_episodes,
                          dagger_steps=1000, mixed_precision="auto",
                          init_from=str(work / "executor" / "best"),
                          resume=(run / "last").exists()))
        de = f"checkpoint:{run / 'last'}"
        policies.insert(2, de)
    results = run_sweep(SweepConfig(
        policies=tuple(policies), sets=sets,
        pairs=tuple(p.name for p in ALL_PAIRS), episodes=args.eval_episodes, workers=2,
        out=str(work / "eval")))
    write_results(work, results)
    heatmaps(work, results)
    comparison_plot(work, results)
    table = markdown_table(results)
    rate = {(c.policy, c.object_set, c.pair): c.rate for c in results}
    teacher = args.teacher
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
