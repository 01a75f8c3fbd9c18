"""The paper's geometric transfer: executors trained on teacher episodes of one group of
shapes each, evaluated zero-shot on the held-out meshes, against the groups' shape distance.

    python bench/shape_transfer.py [--groups cubes,train:3,train:5,train]
        [--eval-sets heldout:2,heldout:3,heldout:5,heldout:6] [--cross] [--pair red-on-blue]
        [--episodes 150] [--steps 3000] [--eval-episodes 50] [--work outputs/shape_transfer]

Teacher: the privileged scripted expert (98-100% on every shape, so that what the students
transfer is not bounded by a teacher's own reach on a shape), its successful ``--pair``
episodes on each training group's objects (object sets as ``POOL:AXES``, see
``de_distill.sim.objects.shape_pool``). Each group's episodes are rendered (sim backend,
mask+edge) and one executor is behaviour-cloned on them with the demo's batch (the default
budget, 150 episodes and 3000 steps a group, three quarters of the demo's, keeps the four
trainings and the sweep within about an hour on two cores).
One sweep then runs every executor on the evaluation sets (default: the held-out objects by
deformation axis, 9 each, together all 36) and, with ``--cross``, on every training group;
episode i of each cell on seed 100000 + i. The distance of a training group to an evaluation
set is the mean over the set's objects of the distance to the nearest training object, in
shape parameters scaled to unit spread over all 139 meshes (``shape_parameters``). Prints
the table, one JSON object (cells, distances, each group's pooled held-out rate with its 95%
interval) and a one-line summary; writes ``shape_transfer.png`` (success against distance).
Every stage resumes from what WORK holds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from students import bc_student

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import is_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.eval.report import markdown_table, pooled_rate, write_results
from de_distill.eval.stats import wilson_interval
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim.objects import (
    SHAPE_PARAMETERS,
    TEST_TRIPLETS,
    shape_parameters,
    shape_pool,
)


def group_objects(name: str) -> tuple[str, ...]:
    """The object ids an object set holds (a test triplet's, or a pool's)."""
    return tuple(dict.fromkeys(TEST_TRIPLETS[name])) if name in TEST_TRIPLETS \
        else shape_pool(name)


def shape_distance(train_ids: tuple[str, ...], eval_ids: tuple[str, ...]) -> float:
    """Mean over ``eval_ids`` of the distance to the nearest of ``train_ids``, parameters
    scaled to unit standard deviation over every mesh (constant ones dropped)."""
    every = shape_pool("train") + shape_pool("heldout") + tuple(
        {i for ids in TEST_TRIPLETS.values() for i in ids})
    table = np.array([[shape_parameters(i)[k] for k in SHAPE_PARAMETERS] for i in every],
                     dtype=float)
    spread = table.std(0)
    keep = spread > 0
    scaled = {i: row[keep] / spread[keep] for i, row in zip(every, table, strict=True)}
    train = np.array([scaled[i] for i in train_ids])
    return float(np.mean([np.linalg.norm(train - scaled[i], axis=1).min() for i in eval_ids]))


def _plot(path: Path, points: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for group in dict.fromkeys(p["group"] for p in points):
        mine = [p for p in points if p["group"] == group]
        x = [p["distance"] for p in mine]
        y = [p["rate"] for p in mine]
        err = [[p["rate"] - p["ci"][0] for p in mine], [p["ci"][1] - p["rate"] for p in mine]]
        ax.errorbar(x, y, yerr=err, fmt="o", capsize=3, label=f"trained on {group}")
    ax.set_xlabel("shape distance to the training objects")
    ax.set_ylabel("success (95% interval)")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--groups", default="cubes,train:3,train:5,train")
    parser.add_argument("--eval-sets", default="heldout:2,heldout:3,heldout:5,heldout:6")
    parser.add_argument("--cross", action="store_true",
                        help="also evaluate every executor on every training group")
    parser.add_argument("--pair", default="red-on-blue")
    parser.add_argument("--episodes", type=int, default=150)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--eval-episodes", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", default="outputs/shape_transfer")
    args = parser.parse_args()
    work, start = Path(args.work), time.time()
    groups, eval_sets = args.groups.split(","), args.eval_sets.split(",")
    executors: dict[str, str] = {}
    for group in groups:
        slug = group.replace(":", "_")
        episodes, views, run = (work / f"episodes_{slug}", work / f"views_{slug}",
                                work / f"executor_{slug}")
        if not is_dataset(episodes):
            collect(CollectConfig(out=str(episodes), teacher="scripted", task=args.pair,
                                  sets=(group,), episodes=args.episodes, successful_only=True,
                                  workers=args.workers, resume=True))
        if not is_dataset(views):
            render_dataset(RenderConfig(input=str(episodes), out=str(views)))
        executors[group] = bc_student(run, views, "executor", args.steps)
    sets = tuple(dict.fromkeys(eval_sets + (groups if args.cross else [])))
    results = run_sweep(SweepConfig(policies=tuple(executors.values()), sets=sets,
                                    pairs=(args.pair,), episodes=args.eval_episodes,
                                    workers=args.workers, out=str(work / "eval")))
    write_results(work, results)
    points, summary = [], {}
    for group, spec in executors.items():
        mine = [c for c in results if c.policy == spec]
        for cell in mine:
            points.append({"group": group, "eval_set": cell.object_set, "rate": cell.rate,
                           "ci": [cell.ci_low, cell.ci_high], "episodes": cell.episodes,
                           "distance": shape_distance(group_objects(group),
                                                      group_objects(cell.object_set))})
        held = [c for c in mine if c.object_set in eval_sets]
        wins, n = sum(c.successes for c in held), sum(c.episodes for c in held)
        summary[group] = {"heldout_rate": pooled_rate(held), "episodes": n,
                          "ci": list(wilson_interval(wins, n)),
                          "training_objects": len(group_objects(group))}
    _plot(work / "shape_transfer.png", points)
    print(markdown_table(results))
    print(json.dumps({"points": points, "summary": summary,
                      "wall_min": round((time.time() - start) / 60, 1)}))
    print("shape transfer (held-out, pooled): " + ", ".join(
        f"{g} ({s['training_objects']} objects) {s['heldout_rate']:.0%} "
        f"[{s['ci'][0]:.0%}, {s['ci'][1]:.0%}]" for g, s in summary.items()))


if __name__ == "__main__":
    main()
