"""Does the executor's view change when the background does? Same physics states rendered in
the plain scene and under each background, dispatched with every backend and edge method.

    python bench/view_invariance.py [--episodes 12] [--every 20] [--family heldout]

States: the scripted expert's episodes (cubes and sets 1-5 in turn, seeds from
``EVAL_SEED``, layouts no training saw), one state every ``--every`` steps. For each state
and background:
- agreement of the plain and the background view, per channel (``mask``: both object
  channels, ``edge``): |on in both| / |on in either|, pooled over the states (a strict
  measure: the pixels off in both views, most of an image, are not counted);
- the colour backend's masks against the simulator's (ground truth) under the background:
  IoU per visible object (>= 20 pixels), mean (speed: bench/dispatcher_speed.py).
Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np

from de_distill.dispatcher import scene_dispatcher
from de_distill.sim.arena import CAMERA_NAMES, SceneLayout
from de_distill.sim.backgrounds import FAMILIES, PLAIN
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.scene import Scene
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.task import ALL_PAIRS
from de_distill.teachers import make_teacher

SETS = ("cubes", "set1", "set2", "set3", "set4", "set5")
MODES = {"sim/canny": ("sim", "canny"), "sim/silhouette": ("sim", "silhouette"),
         "color/canny": ("color", "canny"), "color/silhouette": ("color", "silhouette")}


def expert_states(episodes: int, every: int) -> list[tuple[tuple, np.ndarray, object]]:
    """(scene objects, physics state, pair) along scripted episodes."""
    states = []
    expert = make_teacher("scripted")
    for i in range(episodes):
        pair = ALL_PAIRS[i % len(ALL_PAIRS)]
        env = RGBStackingEnv(object_set=SETS[i % len(SETS)], render_images=False)
        expert.bind(env)
        obs, _ = env.reset(seed=EVAL_SEED + i, options={"task": pair})
        expert.reset(env.task)
        for t in range(env.config.max_steps):
            if t % every == 0:
                states.append((env.scene.layout.objects, obs["physics"].copy(), pair))
            obs, _, terminated, truncated, _ = env.step(expert.act(obs))
            if terminated or truncated:
                break
        env.close()
    return states


class Scenes:
    """One compiled scene per (objects, background), kept while the same objects last."""

    def __init__(self) -> None:
        self.scenes: dict[SceneLayout, Scene] = {}

    def get(self, objects: tuple, background) -> Scene:
        layout = SceneLayout(objects, background)
        if layout not in self.scenes:
            if len(self.scenes) > 16:
                for scene in self.scenes.values():
                    scene.close()
                self.scenes.clear()
            self.scenes[layout] = Scene(layout, 64)
        return self.scenes[layout]


def _views(scene: Scene, physics: np.ndarray, pair, mode: str) -> dict[str, np.ndarray]:
    backend, edges = MODES[mode]
    dispatcher = scene_dispatcher(scene, backend, "mask+edge", edges, CAMERA_NAMES)
    dispatcher.set_task(pair.text)
    scene.set_state(physics)
    return dispatcher.views(scene.render(CAMERA_NAMES), physics)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--every", type=int, default=20)
    parser.add_argument("--family", choices=tuple(FAMILIES), default="heldout")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    states = expert_states(args.episodes, args.every)
    scenes = Scenes()
    counts = {(m, b.name, ch): [0, 0] for m in MODES for b in FAMILIES[args.family]
              for ch in ("mask", "edge")}
    ious: dict[str, list[float]] = {b.name: [] for b in FAMILIES[args.family]}
    for objects, physics, pair in states:
        plain = scenes.get(objects, PLAIN)
        reference = {m: _views(plain, physics, pair, m) for m in MODES}
        for background in FAMILIES[args.family]:
            scene = scenes.get(objects, background)
            views = {m: _views(scene, physics, pair, m) for m in MODES}
            for mode in MODES:
                for cam in CAMERA_NAMES:
                    a, b = reference[mode][cam] > 0, views[mode][cam] > 0
                    for ch, sl in (("mask", slice(0, 2)), ("edge", slice(2, 3))):
                        counts[mode, background.name, ch][0] += int((a[..., sl] & b[..., sl]).sum())
                        counts[mode, background.name, ch][1] += int((a[..., sl] | b[..., sl]).sum())
            truth, colour = views["sim/silhouette"], views["color/silhouette"]
            for cam in CAMERA_NAMES:
                for k in range(2):
                    t, c = truth[cam][..., k] > 0, colour[cam][..., k] > 0
                    if t.sum() >= 20:
                        ious[background.name].append((t & c).sum() / (t | c).sum())
    agreement = {f"{m}/{ch}": {b: round(counts[m, b, ch][0] / max(counts[m, b, ch][1], 1), 4)
                               for b in (x.name for x in FAMILIES[args.family])}
                 for m in MODES for ch in ("mask", "edge")}
    mean_agreement = {k: round(float(np.mean(list(v.values()))), 4) for k, v in agreement.items()}
    colour_iou = {b: round(float(np.mean(v)), 4) for b, v in ious.items()}
    print(json.dumps({"states": len(states), "family": args.family,
                      "agreement": agreement, "mean_agreement": mean_agreement,
                      "colour_iou_vs_sim": colour_iou,
                      "colour_iou_mean": round(float(np.mean(list(colour_iou.values()))), 4)}))
    print(f"view invariance over {len(states)} states x {len(FAMILIES[args.family])} "
          f"{args.family} backgrounds (mask / edge agreement with the plain scene): "
          + ", ".join(f"{m} {mean_agreement[m + '/mask']:.3f} / {mean_agreement[m + '/edge']:.3f}"
                      for m in MODES)
          + f"; colour IoU vs sim {np.mean(list(colour_iou.values())):.3f}")


if __name__ == "__main__":
    main()
