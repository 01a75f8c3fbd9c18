"""RL fine-tuning of a distilled D/E executor: success before and after, all six pairs.

    python bench/finetune.py [--policy outputs/hindsight_transfer/executor_dagger/last]
        [--algo self-imitation|ppo] [--sets cubes,set1,...,set5] [--eval-episodes 5]
        [--rounds 4] [--episodes 300] [--round-steps 1500] [--noise 0.1]
        [--cell-weighting uniform] [--cell-sampling uniform]                (self-imitation)
        [--steps 100000] [--evals 2] [--bc-coef 1.0]                         (ppo)

Fine-tunes ``--policy`` over all six colour pairs on ``--sets`` (``de-distill finetune``):
by success-filtered self-imitation (``--rounds`` x ``--episodes`` rollouts, ``--round-steps``
optimiser steps after each), or by PPO + BC regulariser within ``--steps`` environment steps;
then evaluates the policy before, the best checkpoint and the last one (once if they are the
same; same seeds, every pair and set).
Prints one JSON object and a one-line summary: mean success on the five pairs the BC
student never saw, and on red-on-blue.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from de_distill.distill.ppo import FinetuneConfig, finetune
from de_distill.distill.self_imitation import SelfImitationConfig, self_imitate
from de_distill.eval.report import markdown_table
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim.seeds import FINETUNE_SWEEP_SEED
from de_distill.sim.task import ALL_PAIRS

SETS = ("cubes", "set1", "set2", "set3", "set4", "set5")


def _summary(results, sets: tuple[str, ...], policy: str) -> dict:
    """Means over sets 1-5 (or the given sets, if those are only cubes) and every cell."""
    cells = {(c.object_set, c.pair): c.rate for c in results if c.policy == policy}
    unseen = [p.name for p in ALL_PAIRS if p.name != "red-on-blue"]
    shapes = [s for s in sets if s != "cubes"] or list(sets)
    return {
        "red_on_blue": sum(cells[s, "red-on-blue"] for s in shapes) / len(shapes),
        "unseen_pairs": sum(cells[s, p] for s in shapes for p in unseen) / (5 * len(shapes)),
        "cells": {f"{s}/{p}": cells[s, p] for s, p in cells},
    }


def _rollout_steps(run: Path) -> int:
    """Environment steps of a self-imitation run's rollouts (its last checkpoint's history)."""
    history = json.loads((run / "last" / "train_state.json").read_text())["history"]
    return sum(h.get("rollout_env_steps", 0) for h in history)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--policy", default="outputs/hindsight_transfer/executor_dagger/last")
    parser.add_argument("--algo", choices=("self-imitation", "ppo"), default="self-imitation")
    parser.add_argument("--rounds", type=int, default=4, help="self-imitation rounds")
    parser.add_argument("--episodes", type=int, default=300,
                        help="self-imitation rollouts per round")
    parser.add_argument("--round-steps", type=int, default=1500,
                        help="self-imitation optimiser steps per round")
    parser.add_argument("--noise", type=float, default=0.1,
                        help="self-imitation velocity noise while rolling out")
    parser.add_argument("--cell-weighting", default="uniform",
                        help="self-imitation: uniform or inverse-success")
    parser.add_argument("--cell-sampling", default="uniform",
                        help="self-imitation rollouts' cells: uniform or failure")
    parser.add_argument("--steps", type=int, default=100_000, help="PPO environment steps")
    parser.add_argument("--sets", default=",".join(SETS))
    parser.add_argument("--evals", type=int, default=2,
                        help="in-run evaluations after the BC policy's own (2 episodes a cell)")
    parser.add_argument("--eval-episodes", type=int, default=5,
                        help="episodes per cell of the sweep before/after")
    parser.add_argument("--bc-coef", type=float, default=1.0,
                        help="weight of the penalty towards the BC policy")
    parser.add_argument("--work", default="outputs/finetune")
    args = parser.parse_args()
    sets = tuple(args.sets.split(","))
    work = Path(args.work)
    start = time.time()
    resume = (work / "run" / "last").exists()
    if args.algo == "ppo":
        run = finetune(FinetuneConfig(policy=args.policy, out=str(work / "run"), sets=sets,
                                      steps=args.steps, bc_coef=args.bc_coef,
                                      eval_every=max(args.steps // args.evals, 1),
                                      resume=resume))
        budget = {"steps": args.steps, "bc_coef": args.bc_coef}
    else:
        run = self_imitate(SelfImitationConfig(
            policy=args.policy, out=str(work / "run"), sets=sets, rounds=args.rounds,
            episodes=args.episodes, steps=args.round_steps, noise=args.noise,
            cell_weighting=args.cell_weighting, cell_sampling=args.cell_sampling,
            resume=resume))
        budget = {"rounds": args.rounds, "episodes": args.episodes,
                  "round_steps": args.round_steps, "noise": args.noise,
                  "cell_weighting": args.cell_weighting, "cell_sampling": args.cell_sampling,
                  "env_steps": _rollout_steps(run)}
    train_s = time.time() - start
    before, after = f"checkpoint:{args.policy}", f"checkpoint:{run / 'best'}"
    weights = [(run / c / "model.safetensors").read_bytes() for c in ("best", "last")]
    final = after if weights[0] == weights[1] else f"checkpoint:{run / 'last'}"
    results = run_sweep(SweepConfig(policies=tuple(dict.fromkeys((before, after, final))),
                                    sets=sets,
                                    pairs=tuple(p.name for p in ALL_PAIRS),
                                    episodes=args.eval_episodes, workers=2,
                                    seed=FINETUNE_SWEEP_SEED, out=str(work / "eval")))
    print(markdown_table(results))
    result = {"algo": args.algo, **budget, "finetune_s": round(train_s),
              "eval_episodes": args.eval_episodes,
              "before": _summary(results, sets, before), "after": _summary(results, sets, after),
              "final": _summary(results, sets, final)}
    print(json.dumps(result))
    b, a, f = result["before"], result["after"], result["final"]
    env_steps = budget.get("env_steps", args.steps)
    print(f"finetune {args.algo} ({env_steps} env steps, {train_s / 60:.0f} min): unseen pairs "
          f"{b['unseen_pairs']:.0%} -> best {a['unseen_pairs']:.0%} / last "
          f"{f['unseen_pairs']:.0%}, red-on-blue {b['red_on_blue']:.0%} -> best "
          f"{a['red_on_blue']:.0%} / last {f['red_on_blue']:.0%}")


if __name__ == "__main__":
    main()
