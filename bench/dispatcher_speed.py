"""Dispatcher throughput with ``mask+edge``: frames/s, a frame being 3 cameras at 64x64.

    python bench/dispatcher_speed.py [--frames 2000]

One core (OpenCV and llvmpipe limited to one thread). Prints one JSON object and a summary.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("LP_NUM_THREADS", "1")

import cv2  # noqa: E402

from de_distill.dispatcher import ColorSegmenter, Dispatcher, SimSegmenter  # noqa: E402
from de_distill.sim import RGBStackingEnv  # noqa: E402
from de_distill.sim.arena import CAMERA_NAMES  # noqa: E402


def _rate(dispatcher: Dispatcher, frames: list[tuple[dict, object]]) -> float:
    start = time.perf_counter()
    for images, physics in frames:
        dispatcher.views(images, physics)
    return len(frames) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=2000)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    env = RGBStackingEnv(object_set="set1")
    obs, _ = env.reset(seed=0)
    frames = []
    for i in range(args.frames):
        if i % 200 == 0:
            obs, _ = env.reset(seed=i)
        obs, *_ = env.step(env.action_space.sample())
        frames.append(({c: obs[c] for c in CAMERA_NAMES}, obs["physics"]))
    rates = {}
    for name, segmenter in (("color", ColorSegmenter()), ("sim", SimSegmenter(env.scene))):
        d = Dispatcher(segmenter, "mask+edge")
        d.set_task("stack red on blue")
        rates[name] = round(_rate(d, frames), 1)
    print(json.dumps({"frames_per_s": rates, "frame": "3 cameras at 64x64", "threads": 1}))
    print(f"dispatcher mask+edge: color {rates['color']:.0f} frames/s, "
          f"sim {rates['sim']:.0f} frames/s (3 cameras at 64x64, one core)")


if __name__ == "__main__":
    main()
