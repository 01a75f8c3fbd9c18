"""Why an executor's single stacks fail: each failed episode classified from the physics.

    python bench/single_stack_failures.py --policy checkpoint:RUN/last [--policy scripted]
        [--task red-on-blue] [--sets set1,set2,set3] [--episodes 30] [--steps 400,800]

Each episode is a one-call program (``run_program``: seeds ``EVAL_SEED``+, as ``eval``'s cells,
ending on the success signal) that runs up to the largest of ``--steps``; the bench counts
the successes within each limit (is a failure slowness or inability?) and names every
failure at the largest as the program benchmark does (``never-grasped``, ``not-stacked``,
``fell-off``, ``not-released``). Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

from students import add_single_stack_flags

from de_distill.dispatcher.parsing import ExecutorCall
from de_distill.dispatcher.programs import Program
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.tasks import StackTask
from de_distill.teachers import make_teacher
from de_distill.teachers.program_rollout import make_program_env, run_program


def run(policy_spec: str, task: StackTask, object_set: str, episodes: int,
        limits: list[int]) -> dict:
    """Successes within each limit and the failures by kind, for one policy on one set."""
    program = Program("single-stack", (ExecutorCall("stack", (task.top, task.bottom)),))
    env = make_program_env(program, object_set, max(limits))
    policy = make_teacher(policy_spec)
    policy.bind(env)
    within, failures = Counter(), Counter()
    for i in range(episodes):
        result = run_program(env, policy, program, seed=EVAL_SEED + i, switch="success",
                             time_limit=max(limits))
        for limit in limits:
            within[limit] += result.success and result.steps <= limit
        if not result.success:
            failures[result.failure.split(": ")[1]] += 1
    env.close()
    return {"policy": policy_spec, "set": object_set, "episodes": episodes,
            "successes_within": {str(k): within[k] for k in limits},
            "failures": dict(failures)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_single_stack_flags(parser)
    parser.add_argument("--steps", default="400,800", help="step limits, comma-separated")
    args = parser.parse_args()
    start = time.time()
    task = StackTask.parse(args.task)
    limits = sorted(int(s) for s in args.steps.split(","))
    cells = [run(spec, task, s, args.episodes, limits)
             for spec in args.policy for s in args.sets.split(",")]
    print(json.dumps({"task": args.task, "steps": limits, "cells": cells,
                      "seconds": round(time.time() - start, 1)}))
    parts = []
    for spec in args.policy:
        mine = [c for c in cells if c["policy"] == spec]
        n = sum(c["episodes"] for c in mine)
        rates = "/".join(f"{sum(c['successes_within'][str(k)] for c in mine)}" for k in limits)
        kinds = sum((Counter(c["failures"]) for c in mine), Counter())
        parts.append(f"{spec} {rates} of {n} within {'/'.join(map(str, limits))} steps, "
                     f"failures {dict(kinds)}")
    print(f"summary: {args.task} on {args.sets}: " + "; ".join(parts))


if __name__ == "__main__":
    main()
