"""LeRobot's evaluator against ours: the same policy, pair and seeds through `lerobot-eval
--env.type=rgb_stacking` and through `de-distill eval`'s sweep.

    python bench/lerobot_parity.py --student outputs/demo/student/best [--episodes 20]
        [--pair green-on-red] [--work outputs/lerobot_parity]

Rows: the shipped teacher on RGB (red-on-blue); the student on RGB frames through its saved
dispatcher processor (colour backend) against `checkpoint:DIR#color`; the student on views
rendered by the env (`--env.representation=mask+edge --env.backend=sim`, the student's edge
method) against `checkpoint:DIR`. A checkpoint saved before processors existed is given them
first (`de-distill migrate`, into a copy). Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from de_distill.distill.checkpoints import migrate_checkpoint
from de_distill.distill.policy_teacher import PRETRAINED_DIR, load_policy
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim.seeds import EVAL_SEED


def lerobot_eval(policy: Path, pair: str, episodes: int, out: Path, *flags: str) -> dict:
    """``lerobot-eval``'s successes and mean return (one env at a time, seeds EVAL_SEED+i)."""
    shutil.rmtree(out, ignore_errors=True)
    subprocess.run([str(Path(sys.executable).with_name("lerobot-eval")),
                    "--env.type=rgb_stacking", f"--env.task={pair}", f"--policy.path={policy}",
                    f"--eval.n_episodes={episodes}", "--eval.batch_size=1",
                    f"--seed={EVAL_SEED}", "--policy.device=cpu", f"--output_dir={out}",
                    *flags], check=True, capture_output=True)
    metrics = json.loads((out / "eval_info.json").read_text())["per_task"][0]["metrics"]
    return {"successes": int(sum(metrics["successes"])),
            "mean_return": sum(metrics["sum_rewards"]) / episodes}


def ours(policy: str, pair: str, episodes: int) -> dict:
    [cell] = run_sweep(SweepConfig(policies=(policy,), pairs=(pair,), episodes=episodes,
                                   workers=2), progress=False)
    return {"successes": cell.successes, "mean_return": cell.mean_return}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--student", required=True, help="a D/E executor checkpoint")
    parser.add_argument("--pair", default="green-on-red", help="the student's pair")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--work", default="outputs/lerobot_parity")
    args = parser.parse_args()
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    student = work / "student"
    if not (student / "policy_preprocessor.json").is_file():
        shutil.rmtree(student, ignore_errors=True)
        shutil.copytree(args.student, student)
        migrate_checkpoint(student)
    start = time.time()
    edges = load_policy(student).config.edge_method
    rows = [
        ("teacher rgb", "pretrained", PRETRAINED_DIR, "red-on-blue", ()),
        ("student rgb via processor", f"checkpoint:{student}#color", student, args.pair, ()),
        ("student env views", f"checkpoint:{student}", student, args.pair,
         ("--env.representation=mask+edge", "--env.backend=sim", f"--env.edge_method={edges}")),
    ]
    result = []
    for name, spec, path, pair, flags in rows:
        theirs = lerobot_eval(path, pair, args.episodes, work / name.replace(" ", "_"), *flags)
        mine = ours(spec, pair, args.episodes)
        result.append({"row": name, "pair": pair, "episodes": args.episodes,
                       "lerobot_eval": theirs, "de_distill_eval": mine})
    print(json.dumps({"rows": result, "wall_s": round(time.time() - start, 1)}))
    print("lerobot-eval vs de-distill eval: " + "; ".join(
        f"{r['row']} {r['lerobot_eval']['successes']}/{r['episodes']} vs "
        f"{r['de_distill_eval']['successes']}/{r['episodes']}" for r in result))


if __name__ == "__main__":
    main()
