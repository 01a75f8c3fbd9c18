"""Environment throughput: env steps/s with 3 cameras at 64x64, one and two processes.

    python bench/env_speed.py [--steps 2000]

Also measures, in the same run, raw physics (no rendering) and render-only rates.
Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

import numpy as np


def _env_rate(steps: int, render: bool) -> float:
    from de_distill.sim.env import RGBStackingEnv

    env = RGBStackingEnv(object_set="cubes", render_images=render, terminate_on_success=False)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(steps):
        _, _, _, truncated, _ = env.step(rng.uniform(-1, 1, 5))
        if truncated:
            env.reset(seed=i)
    return steps / (time.perf_counter() - start)


def _render_rate(frames: int) -> float:
    from de_distill.sim.env import RGBStackingEnv

    env = RGBStackingEnv(object_set="cubes")
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(frames):
        env.scene.render()
    return frames / (time.perf_counter() - start)


def _worker(kind: str, steps: int, queue: mp.Queue) -> None:
    rate = {"env": lambda: _env_rate(steps, render=True),
            "physics": lambda: _env_rate(steps, render=False),
            "render": lambda: _render_rate(steps)}[kind]()
    queue.put(rate)


def _in_processes(kind: str, steps: int, n: int) -> list[float]:
    """Run ``n`` measurements at once, each in a fresh process (same conditions for all)."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(kind, steps, queue)) for _ in range(n)]
    for p in procs:
        p.start()
    rates = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return rates


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    os.environ.setdefault("LP_NUM_THREADS", "1")
    (one,) = _in_processes("env", args.steps, 1)
    (physics,) = _in_processes("physics", args.steps, 1)
    (render,) = _in_processes("render", args.steps, 1)
    two = _in_processes("env", args.steps, 2)
    result = {
        "env_steps_per_s_1proc": round(one, 1),
        "env_steps_per_s_2proc_each": [round(r, 1) for r in two],
        "env_steps_per_s_2proc_total": round(sum(two), 1),
        "physics_only_steps_per_s": round(physics, 1),
        "render_only_frames_per_s": round(render, 1),
        "cameras": 3,
        "image_size": 64,
    }
    print(json.dumps(result))
    print(f"env: {one:.0f} steps/s (1 proc), {sum(two):.0f} steps/s (2 procs), physics-only "
          f"{physics:.0f}/s, render-only {render:.0f} 3-camera frames/s")


if __name__ == "__main__":
    main()
