"""Dispatcher programs: success and the cause of every failure, per executor, set and rule.

    python bench/programs.py [--policy scripted --policy checkpoint:outputs/demo/student/best]
        [--programs triple-stack,two-towers,four-stack] [--sets cubes] [--switch time,success]
        [--episodes 50] [--retries 0] [--chunk 10] [--workers 2] [--out outputs/bench_programs]

Every (policy, program, switch rule, set) cell runs ``--episodes`` program episodes with seeds
``EVAL_SEED``+ (the same initial states for every policy), in chunks of ``--chunk`` episodes
spread over ``--workers`` processes; each finished chunk is cached under ``--out`` so an
interrupted run resumes. ``--retries N`` gives the dispatcher N turns to repeat a call whose
stack does not stand (``dispatcher.programs.ProgramCursor``; 0, the default: the paper's
programs). Failed episodes are classified from the physics
(``de_distill.teachers.program_rollout.FAILURE_KINDS``). Prints one JSON object (every cell:
rate, 95% Wilson interval, failure counts, the paper's real-robot rate) and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from concurrent.futures import as_completed
from pathlib import Path

from de_distill.eval.stats import wilson_interval
from de_distill.eval.sweep import SweepConfig, run_cell, weights_digest
from de_distill.parallel import make_pool
from de_distill.sim.seeds import EVAL_SEED

PAPER = {"two-towers": 0.46, "triple-stack": 0.38}
"""The D/E paper's real-robot success rates of its two programs."""


def _chunk_file(out: Path, key: tuple, digest: str) -> Path:
    policy, program, switch, object_set, retries, seed, n = key
    slug = "".join(c if c.isalnum() or c in "-." else "_" for c in policy)[-60:]
    rule = f"{switch}_r{retries}" if retries else switch
    return out / "chunks" / f"{slug}_{digest}__{program}__{rule}__{object_set}__{seed}_{n}.json"


def _run_chunk(key: tuple) -> dict:
    policy, program, switch, object_set, retries, seed, n = key
    cfg = SweepConfig(policies=(policy,), sets=(object_set,), episodes=n, seed=seed,
                      program=program, switch=switch, retries=retries)
    cell = run_cell(cfg, policy, object_set, program)
    return {"successes": cell.successes, "episodes": cell.episodes, "failures": cell.failures}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", default=None,
                        help="executor to run the programs with, repeatable (scripted, "
                             "checkpoint:DIR, ...; default: the expert and make demo's student)")
    parser.add_argument("--programs", default="triple-stack,two-towers,four-stack",
                        help="comma-separated dispatcher programs")
    parser.add_argument("--sets", default="cubes", help="comma-separated object sets")
    parser.add_argument("--switch", default="time,success",
                        help="comma-separated rules for moving to a program's next call")
    parser.add_argument("--episodes", type=int, default=50, help="program episodes per cell")
    parser.add_argument("--retries", type=int, default=0,
                        help="turns the dispatcher may add to repeat a call whose stack does "
                             "not stand (0: the paper's programs)")
    parser.add_argument("--chunk", type=int, default=10,
                        help="episodes per cached chunk (the unit of resuming)")
    parser.add_argument("--seed", type=int, default=EVAL_SEED,
                        help="seed of a cell's first episode")
    parser.add_argument("--workers", type=int, default=2, help="processes running chunks")
    parser.add_argument("--out", default="outputs/bench_programs",
                        help="folder of cached chunks; a re-run reuses them")
    args = parser.parse_args()
    policies = tuple(args.policy or ("scripted", "checkpoint:outputs/demo/student/best"))
    cells = [(p, prog, sw, s, args.retries) for p in policies
             for prog in args.programs.split(",") for sw in args.switch.split(",")
             for s in args.sets.split(",")]
    for policy, program, switch, object_set, retries in cells:  # bad input fails first
        SweepConfig(policies=(policy,), sets=(object_set,), program=program,
                    switch=switch, retries=retries).validate()
    out = Path(args.out)
    digests = {p: weights_digest(p) or "code" for p in policies}
    keys = [(*cell, args.seed + start, min(args.chunk, args.episodes - start))
            for cell in cells for start in range(0, args.episodes, args.chunk)]
    results: dict[tuple, dict] = {}
    todo = []
    for key in keys:
        path = _chunk_file(out, key, digests[key[0]])
        if path.is_file():
            results[key] = json.loads(path.read_text())
        else:
            todo.append(key)
    start = time.time()
    with make_pool(args.workers, "") as pool:
        futures = {pool.submit(_run_chunk, key): key for key in todo}
        for future in as_completed(futures):
            key = futures[future]
            results[key] = future.result()
            path = _chunk_file(out, key, digests[key[0]])
            path.parent.mkdir(parents=True, exist_ok=True)
            path.with_suffix(".partial").write_text(json.dumps(results[key]))
            path.with_suffix(".partial").replace(path)
            print(f"{len(results)}/{len(keys)} chunks", key, results[key], flush=True)
    table = []
    for policy, program, switch, object_set, retries in cells:
        chunks = [results[k] for k in keys
                  if k[:5] == (policy, program, switch, object_set, retries)]
        successes = sum(c["successes"] for c in chunks)
        episodes = sum(c["episodes"] for c in chunks)
        failures = sum((Counter(c["failures"]) for c in chunks), Counter())
        low, high = wilson_interval(successes, episodes)
        table.append({"policy": policy, "program": program, "switch": switch,
                      "retries": retries, "set": object_set, "successes": successes,
                      "episodes": episodes,
                      "rate": successes / episodes, "ci95": [round(low, 3), round(high, 3)],
                      "failures": dict(failures.most_common()),
                      "paper_real_robot": PAPER.get(program)})
    print(json.dumps({"cells": table, "seconds": round(time.time() - start, 1)}, indent=1))
    print("summary: " + "; ".join(
        f"{c['policy']} {c['program']} {c['switch']}"
        f"{' retries ' + str(c['retries']) if c['retries'] else ''} {c['set']} "
        f"{c['successes']}/{c['episodes']}" for c in table))


if __name__ == "__main__":
    main()
