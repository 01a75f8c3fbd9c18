"""Render the README's picture of the views: per camera, RGB beside the executor's channels.

    python docs/make_figures.py   # writes docs/views.png
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from de_distill.sim import RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES


def main() -> None:
    env = RGBStackingEnv(object_set="set1", image_size=128)
    obs, _ = env.reset(seed=1, options={"task": "stack red on blue"})
    seg = env.scene.segmentation()
    labels = {n: k + 1 for k, n in enumerate(env.scene.object_names)}
    rows = []
    for cam in CAMERA_NAMES:
        rgb = obs[cam]
        top = (seg[cam] == labels["red"]).astype(np.uint8) * 255
        bottom = (seg[cam] == labels["blue"]).astype(np.uint8) * 255
        edges = cv2.Canny(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), 50, 150)
        tiles = [rgb] + [np.repeat(c[..., None], 3, -1) for c in (top, bottom, edges)]
        rows.append(np.concatenate([np.pad(t, ((2, 2), (2, 2), (0, 0)), constant_values=255)
                                    for t in tiles], axis=1))
    out = Path(__file__).with_name("views.png")
    cv2.imwrite(str(out), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR))
    print(out)


if __name__ == "__main__":
    main()
