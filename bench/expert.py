"""Scripted expert success per object set (red on blue) and per colour pair (cubes).

    python bench/expert.py [--episodes 100] [--workers 2]

Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time

from de_distill.eval.report import markdown_table
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim.task import ALL_PAIRS

SETS = ("cubes", "set1", "set2", "set3", "set4", "set5")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    start = time.time()
    per_set = run_sweep(SweepConfig(sets=SETS, pairs=("red-on-blue",), episodes=args.episodes,
                                    workers=args.workers), progress=False)
    per_pair = run_sweep(SweepConfig(sets=("cubes",), pairs=tuple(p.name for p in ALL_PAIRS),
                                     episodes=args.episodes, workers=args.workers),
                         progress=False)
    result = {
        "episodes_per_cell": args.episodes,
        "red_on_blue_per_set": {c.object_set: c.rate for c in per_set},
        "cubes_per_pair": {c.pair: c.rate for c in per_pair},
        "wall_s": round(time.time() - start, 1),
    }
    print(markdown_table(per_set))
    print(markdown_table(per_pair))
    print(json.dumps(result))
    worst_set = min(per_set, key=lambda c: c.rate)
    worst_pair = min(per_pair, key=lambda c: c.rate)
    print(f"expert: red-on-blue min {worst_set.rate:.0%} ({worst_set.object_set}), "
          f"cubes pairs min {worst_pair.rate:.0%} ({worst_pair.pair}), "
          f"{args.episodes} episodes/cell, {result['wall_s']} s")


if __name__ == "__main__":
    main()
