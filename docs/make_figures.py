"""Render the README's picture of the views: per camera, RGB beside the executor's channels.

    python docs/make_figures.py   # writes docs/views.png
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from de_distill.dispatcher import Dispatcher, SimSegmenter
from de_distill.sim import RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES


def main() -> None:
    env = RGBStackingEnv(object_set="set1", image_size=128)
    obs, _ = env.reset(seed=1, options={"task": "stack red on blue"})
    dispatcher = Dispatcher(SimSegmenter(env.scene), "mask+edge")
    dispatcher.set_task("stack red on blue")
    views = dispatcher.views({c: obs[c] for c in CAMERA_NAMES}, obs["physics"])
    rows = []
    for cam in CAMERA_NAMES:
        channels = [views[cam][..., k] for k in range(3)]  # top mask, bottom mask, edges
        tiles = [obs[cam]] + [np.repeat(c[..., None], 3, -1) for c in channels]
        rows.append(np.concatenate([np.pad(t, ((2, 2), (2, 2), (0, 0)), constant_values=255)
                                    for t in tiles], axis=1))
    out = Path(__file__).with_name("views.png")
    cv2.imwrite(str(out), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR))
    print(out)


if __name__ == "__main__":
    main()
