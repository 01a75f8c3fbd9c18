"""The paper's lift transfer: an executor that only ever saw "lift red" lifts green and blue
once the dispatcher points it at them; a monolithic student of the same episodes does not.

    python bench/lift.py [--episodes 200] [--steps 4000] [--monolithic-steps 4000]
        [--eval-episodes 30] [--sets cubes,set1,...,set5] [--work outputs/lift]

Teacher: the privileged scripted expert held to "lift red" (no monolithic lift policy is
shipped), its successful episodes on the demo's collection sets. Rendered through the
dispatcher (sim backend, mask+edge: one object's mask and the edges), one executor behaviour-
cloned with the demo's batch and schedule, the monolithic student on the RGB episodes beside
it, then one sweep: the expert (the ceiling), executor and monolithic on lift-red (seen),
lift-green and lift-blue (unseen), episode i of each cell on seed 100000 + i. Every stage
resumes from what WORK holds. Prints the table, one JSON object (every cell, per policy and
set the seen and unseen rates) and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from students import bc_student

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import is_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.eval.demo import DemoConfig
from de_distill.eval.report import heatmaps, markdown_table, pooled_rate, write_results
from de_distill.eval.sweep import SweepConfig, run_sweep

SEEN, UNSEEN = "lift-red", ("lift-green", "lift-blue")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=DemoConfig.episodes)
    parser.add_argument("--steps", type=int, default=DemoConfig.steps,
                        help="BC steps of the executor")
    parser.add_argument("--monolithic-steps", type=int, default=DemoConfig.steps,
                        help="BC steps of the monolithic student (0: none)")
    parser.add_argument("--eval-episodes", type=int, default=30)
    parser.add_argument("--sets", default="cubes,set1,set2,set3,set4,set5")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", default="outputs/lift")
    args = parser.parse_args()
    work, start = Path(args.work), time.time()
    episodes, views = work / "teacher_rgb", work / "teacher_views"
    if not is_dataset(episodes):
        collect(CollectConfig(out=str(episodes), teacher="scripted", task=SEEN,
                              sets=DemoConfig.collect_sets, episodes=args.episodes,
                              successful_only=True, workers=args.workers, resume=True))
    if not is_dataset(views):
        render_dataset(RenderConfig(input=str(episodes), out=str(views)))
    policies = {"scripted expert": "scripted"}
    runs = [("executor", views, args.steps)]
    if args.monolithic_steps:
        runs.append(("monolithic", episodes, args.monolithic_steps))
    for arch, dataset, steps in runs:
        policies[f"{arch} (lift red only)"] = bc_student(work / arch, dataset, arch, steps)
    results = run_sweep(SweepConfig(policies=tuple(policies.values()),
                                    sets=tuple(args.sets.split(",")), pairs=(SEEN, *UNSEEN),
                                    episodes=args.eval_episodes, workers=args.workers,
                                    out=str(work / "eval")))
    write_results(work, results)
    heatmaps(work, results)
    summary: dict[str, dict] = {}
    for name, spec in policies.items():
        cells = [c for c in results if c.policy == spec]
        per_set = {}
        for object_set in dict.fromkeys(c.object_set for c in cells):
            rates = {c.pair: c.rate for c in cells if c.object_set == object_set}
            per_set[object_set] = rates | {
                "largest_gap_to_red": max(rates[SEEN] - rates[p] for p in UNSEEN)}
        summary[name] = {"seen": pooled_rate([c for c in cells if c.pair == SEEN]),
                         "unseen": pooled_rate([c for c in cells if c.pair in UNSEEN]),
                         "episodes": sum(c.episodes for c in cells), "per_set": per_set}
    print(markdown_table(results))
    print(json.dumps({"cells": [c.to_dict() for c in results], "summary": summary,
                      "wall_min": round((time.time() - start) / 60, 1)}))
    print("lift transfer: " + ", ".join(
        f"{n} red {s['seen']:.0%} green/blue {s['unseen']:.0%} (largest per-set gap "
        f"{max(v['largest_gap_to_red'] for v in s['per_set'].values()):+.0%})"
        for n, s in summary.items()))


if __name__ == "__main__":
    main()
