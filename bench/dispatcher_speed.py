"""Dispatcher throughput with ``mask+edge``: frames/s, a frame being 3 cameras at 64x64.

    python bench/dispatcher_speed.py [--frames 2000]

Both backends with both edge methods: ``canny`` of the image, ``silhouette`` of the
foreground (colour: against one image of the empty workspace).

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
    empty = env.scene.render_empty(CAMERA_NAMES)
    rates = {}
    for edges in ("canny", "silhouette"):
        for name, segmenter in (("color", ColorSegmenter(empty=empty)),
                                ("sim", SimSegmenter(env.scene))):
            if edges == "canny" and name == "color":
                segmenter = ColorSegmenter()  # as before: no empty workspace needed
            d = Dispatcher(segmenter, "mask+edge", edges)
            d.set_task("stack red on blue")
            rates[f"{name}/{edges}"] = round(_rate(d, frames), 1)
    print(json.dumps({"frames_per_s": rates, "frame": "3 cameras at 64x64", "threads": 1}))
    print("dispatcher mask+edge (3 cameras at 64x64, one core): "
          + ", ".join(f"{k} {v:.0f} frames/s" for k, v in rates.items()))


if __name__ == "__main__":
    main()
