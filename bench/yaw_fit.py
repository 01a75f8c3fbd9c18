"""How closely executors follow the recorded expert's velocities on its own frames (offline).

    python bench/yaw_fit.py --checkpoint RUN/last [--checkpoint ...] --dataset VIEWS
        [--episodes 60] [--fast 0.5]

Each checkpoint acts on the first ``--episodes`` episodes of a rendered dataset (the
dispatcher's views and the proprioception as recorded, no closed loop) and its velocities are
compared with the recorded action: the squared error of each component, and on the frames
where the expert turns the wrist fast (|wz| > ``--fast``) the mean |wz| the policy commands
and how often it turns the same way. A policy that turns at half the expert's rate where the
expert turns shows it here before any episode is run. Prints one JSON object and a one-line
summary.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time

import numpy as np
import torch

from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.distill.policy_teacher import load_policy

COMPONENTS = ("vx", "vy", "vz", "wz")


def velocity_fit(predicted: np.ndarray, recorded: np.ndarray, fast: float) -> dict:
    """Fit of predicted (N, 4) velocities to the recorded ones (N, 4): squared error per
    component, and on the frames where |recorded wz| > ``fast`` the mean |predicted wz|, the
    mean |recorded wz| and the share turned the same way."""
    error = ((predicted - recorded) ** 2).mean(0)
    turning = np.abs(recorded[:, 3]) > fast
    wz, expert_wz = predicted[turning, 3], recorded[turning, 3]

    def mean(values: np.ndarray) -> float | None:  # None where no frame turns fast
        return round(float(values.mean()), 3) if turning.any() else None

    return {
        "squared_error": {c: round(float(e), 4) for c, e in zip(COMPONENTS, error, strict=True)},
        "fast_turn_frames": int(turning.sum()),
        "fast_turn_mean_abs_wz": mean(np.abs(wz)),
        "fast_turn_expert_mean_abs_wz": mean(np.abs(expert_wz)),
        "fast_turn_same_sign": mean(np.sign(wz) == np.sign(expert_wz)),
    }


@torch.no_grad()
def predict(policy, episode: dict[str, np.ndarray], batch: int = 256) -> np.ndarray:
    """The policy's velocities (T, 4) on one recorded episode's frames."""
    keys = [f"observation.images.{c}" for c in policy.config.cameras]
    out = []
    for start in range(0, len(episode["action"]), batch):
        frames = {key: torch.from_numpy(episode[key][start:start + batch]).permute(0, 3, 1, 2)
                  for key in keys}
        frames["observation.state"] = torch.as_tensor(
            episode["observation.state"][start:start + batch].copy())
        out.append(policy.select_action(frames)[:, :4].numpy())
    return np.concatenate(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", action="append", required=True, help="repeatable")
    parser.add_argument("--dataset", required=True, help="rendered views (de-distill render)")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--fast", type=float, default=0.5,
                        help="|wz| (normalised) above which the expert counts as turning fast")
    args = parser.parse_args()
    dataset = open_dataset(args.dataset)
    episodes = [read_episode(dataset, i)
                for i in range(min(args.episodes, int(dataset.meta.total_episodes)))]
    recorded = np.concatenate([e["action"][:, :4] for e in episodes])
    started = time.perf_counter()
    results = {}
    for path in args.checkpoint:
        with contextlib.redirect_stdout(sys.stderr):  # LeRobot prints as it loads weights
            policy = load_policy(path).eval()
        policy.reset()
        predicted = np.concatenate([predict(policy, e) for e in episodes])
        results[path] = velocity_fit(predicted, recorded, args.fast)
    print(json.dumps({"dataset": args.dataset, "episodes": len(episodes),
                      "frames": len(recorded), "fast": args.fast, "policies": results,
                      "seconds": round(time.perf_counter() - started, 1)}))
    print(f"yaw fit on {len(recorded)} frames of {len(episodes)} episodes: " + "; ".join(
        f"{path}: wz sq. err. {r['squared_error']['wz']}, fast turns |wz| "
        f"{r['fast_turn_mean_abs_wz']} (expert {r['fast_turn_expert_mean_abs_wz']})"
        for path, r in results.items()))


if __name__ == "__main__":
    main()
