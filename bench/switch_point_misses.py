"""Where an executor's object ends when it fails from a program's switch point.

    python bench/switch_point_misses.py --policy checkpoint:outputs/demo/student/best
        [--stacked blue-on-green] [--task red-on-blue] [--sets cubes] [--episodes 20]
        [--steps 300] [--shift-z 0]

Each episode starts with ``--stacked`` built (triple stack's second call by default) and runs
the ``--task`` for ``--steps`` steps, seeds ``EVAL_SEED``+. At its end the bench records
whether the task's top object is still held, its horizontal distance and height above the
bottom object, and the range of the hand's height over the last 50 steps: a miss beside the
tower and a hover above it read differently. ``--shift-z D`` lowers the hand height the policy
sees by D metres while it holds an object (a probe of whether setting down waits for a
height). Prints one JSON object (every episode and the failures' medians) and a one-line
summary.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from de_distill.sim.env import STATE_NAMES, RGBStackingEnv
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.tasks import StackTask
from de_distill.teachers import make_teacher

Z, GRASP = STATE_NAMES.index("tcp_z"), STATE_NAMES.index("grasp")


def run(policy_spec: str, stacked: str, task: str, object_set: str, episodes: int, steps: int,
        shift_z: float) -> list[dict]:
    """One record per episode: success, what is held at the end, where the top object is."""
    env = RGBStackingEnv(object_set=object_set, max_steps=steps)
    policy = make_teacher(policy_spec)
    policy.bind(env)
    goal = StackTask.parse(task)
    records = []
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + i,
                           options={"task": goal, "stacked": [stacked]})
        policy.reset(goal)
        hand = []
        for _ in range(steps):
            seen = dict(obs)
            if shift_z and obs["state"][GRASP] > 0.5:
                seen["state"] = obs["state"].copy()
                seen["state"][Z] -= shift_z
            obs, _, terminated, truncated, info = env.step(policy.act(seen))
            hand.append(float(env.scene.tcp_pos()[2]))
            if terminated or truncated:
                break
        offset = env.scene.object_pos(goal.top) - env.scene.object_pos(goal.bottom)
        records.append({"seed": EVAL_SEED + i, "success": bool(info["success"]),
                        "held": env.scene.grasped_object(),
                        "distance_xy_cm": round(float(np.hypot(*offset[:2])) * 100, 1),
                        "height_cm": round(float(offset[2]) * 100, 1),
                        "hand_z_last50_cm": [round(min(hand[-50:]) * 100, 1),
                                             round(max(hand[-50:]) * 100, 1)]})
    env.close()
    return records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True)
    parser.add_argument("--stacked", default="blue-on-green")
    parser.add_argument("--task", default="red-on-blue")
    parser.add_argument("--sets", default="cubes")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--shift-z", type=float, default=0.0)
    args = parser.parse_args()
    start = time.time()
    records = run(args.policy, args.stacked, args.task, args.sets, args.episodes, args.steps,
                  args.shift_z)
    goal = StackTask.parse(args.task)
    failed = [r for r in records if not r["success"]]
    held = [r for r in failed if r["held"] == goal.top]
    print(json.dumps({"policy": args.policy, "stacked": args.stacked, "task": args.task,
                      "set": args.sets, "steps": args.steps, "shift_z": args.shift_z,
                      "episodes": records, "seconds": round(time.time() - start, 1),
                      "failed_median_distance_xy_cm": float(np.median(
                          [r["distance_xy_cm"] for r in failed])) if failed else None},
                     indent=1))
    print(f"summary: {args.policy} from {args.stacked}, {args.task}: "
          f"{len(records) - len(failed)}/{len(records)} succeed; of {len(failed)} failures "
          f"{len(held)} still hold {goal.top}, at "
          f"{', '.join(str(r['distance_xy_cm']) for r in held)} cm from {goal.bottom} "
          "horizontally")


if __name__ == "__main__":
    main()
