"""The paper's representation study: one executor per input representation, trained on the
same teacher episodes with the same budget and seed, evaluated on the same episodes.

    python bench/representations.py [--episodes-from DIR] [--episodes 200] [--steps 2000]
        [--monolithic-steps 2000] [--eval-episodes 30] [--sets cubes,set1,...,set5]
        [--pairs red-on-blue,green-on-red] [--work outputs/representations]

Teacher episodes: the pretrained red-on-blue teacher's successful ones on cubes, sets 1-5 and
random training objects, collected as `make demo` does (or an RGB dataset given with
--episodes-from, e.g. `outputs/demo/teacher_episodes`). Rendered four ways (mask+edge,
pointer+edge, mask, pointer; sim backend, render's default edges; --workers renders at a
time), one executor behaviour-cloned on each with the demo's batch and schedule (by default
for half the demo's steps), the monolithic student on the RGB episodes beside them
(--monolithic-steps 0: none), then one sweep: every policy on every set and pair, episode i
of each cell on seed 100000 + i. red-on-blue is the seen pair; the others are unseen. Every
stage resumes from what WORK holds. Prints the table, one JSON object (every cell and the
per-representation means) and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from students import bc_student

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import is_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.dispatcher.representations import REPRESENTATIONS
from de_distill.eval.demo import DemoConfig
from de_distill.eval.report import comparison_plot, markdown_table, pooled_rate, write_results
from de_distill.eval.sweep import SweepConfig, run_sweep

SEEN = "red-on-blue"
STEPS = DemoConfig.steps // 2
"""BC steps of every student by default."""


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--teacher", default=DemoConfig.teacher)
    parser.add_argument("--episodes-from", default="",
                        help="an RGB dataset of teacher episodes to reuse instead of collecting")
    parser.add_argument("--episodes", type=int, default=DemoConfig.episodes)
    parser.add_argument("--steps", type=int, default=STEPS, help="BC steps of every executor")
    parser.add_argument("--monolithic-steps", type=int, default=STEPS,
                        help="BC steps of the monolithic student (0: none)")
    parser.add_argument("--eval-episodes", type=int, default=30)
    parser.add_argument("--sets", default="cubes,set1,set2,set3,set4,set5")
    parser.add_argument("--pairs", default=f"{SEEN},green-on-red")
    parser.add_argument("--representations", default=",".join(REPRESENTATIONS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", default="outputs/representations")
    args = parser.parse_args()
    work, start = Path(args.work), time.time()
    sets, pairs = tuple(args.sets.split(",")), tuple(args.pairs.split(","))
    episodes = Path(args.episodes_from) if args.episodes_from else work / "teacher_rgb"
    if args.episodes_from and not is_dataset(episodes):
        parser.error(f"--episodes-from {episodes} is not a LeRobot dataset; give a collected "
                     "one (e.g. outputs/demo/teacher_episodes) or leave the flag out")
    if not is_dataset(episodes):
        collect(CollectConfig(out=str(episodes), teacher=args.teacher,
                              sets=DemoConfig.collect_sets, episodes=args.episodes,
                              successful_only=True, workers=args.workers, resume=True))
    views = {r: work / f"views_{r}" for r in args.representations.split(",")}
    missing = [RenderConfig(input=str(episodes), out=str(v), representation=r)
               for r, v in views.items() if not is_dataset(v)]
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(render_dataset, missing))
    students = {r: bc_student(work / f"executor_{r}", v, "executor", args.steps)
                for r, v in views.items()}
    if args.monolithic_steps:
        students["monolithic (rgb)"] = bc_student(work / "monolithic", episodes, "monolithic",
                                                args.monolithic_steps)
    results = run_sweep(SweepConfig(policies=tuple(students.values()), sets=sets, pairs=pairs,
                                    episodes=args.eval_episodes, workers=args.workers,
                                    out=str(work / "eval")))
    write_results(work, results)
    comparison_plot(work, results)
    summary: dict[str, dict] = {}
    for name, spec in students.items():
        cells = [c for c in results if c.policy == spec]
        seen = [c for c in cells if c.pair == SEEN]
        unseen = [c for c in cells if c.pair != SEEN]
        summary[name] = {"seen": pooled_rate(seen), "unseen": pooled_rate(unseen),
                         "episodes": sum(c.episodes for c in cells)}
    print(markdown_table(results))
    print(json.dumps({"cells": [c.to_dict() for c in results], "summary": summary,
                      "wall_min": round((time.time() - start) / 60, 1)}))
    print("representations: " + ", ".join(f"{n} seen {s['seen']:.0%} unseen {s['unseen']:.0%}"
                                          for n, s in summary.items()))


if __name__ == "__main__":
    main()
