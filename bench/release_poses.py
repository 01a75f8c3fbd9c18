"""Where an executor lets go of the top object, beside whether the stack then holds.

    python bench/release_poses.py --policy checkpoint:RUN/last [--policy scripted]
        [--task red-on-blue] [--sets set1,set2,set3] [--episodes 30] [--steps 400]

Single stacks (seeds ``EVAL_SEED``+, as ``eval``'s cells). At the first release over the
bottom object (the gripper stops holding the top while the top touches the bottom) it
records how far the top's centre of mass is from the bottom's, horizontally (mm; a sheared
bottom's top face is not over its centre: compare with the expert's), how far the top has
tilted since the episode began (degrees) and how fast it moves (mm/s), its tilt when it was
first lifted 2 cm in the gripper (does it turn in the fingers, or while placed?) and how far
the wrist was turned off the expert's grasp axis (``plan_grasp``: the narrowest horizontal
section) when the gripper first closed; then whether the episode succeeded. Medians are
given for the successes and the failures apart: is a lost stack one let go off-centre,
tilted, or moving, or one grasped across a wide section? Prints one JSON object and a
one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from students import add_single_stack_flags

from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.scene import Scene
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.tasks import StackTask
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import act_checked
from de_distill.teachers.scripted import ExpertConfig, plan_grasp

LIFTED = 0.02
"""Height (m) the held top's centre of mass must rise above its start to count as lifted."""


def _up(scene: Scene, name: str) -> np.ndarray:
    """The prop's own z axis in world coordinates."""
    return scene.data.xmat[scene.object_body[name]].reshape(3, 3)[:, 2].copy()


def _tilt(scene: Scene, name: str, up_at_start: np.ndarray) -> float:
    """Degrees the prop has turned away from how it stood at the start."""
    cos = np.clip(_up(scene, name) @ up_at_start, -1.0, 1.0)
    return round(float(np.degrees(np.arccos(cos))), 1)


def grasp_yaw_error(scene: Scene, name: str) -> float:
    """Degrees between the wrist's closing direction and the prop's nearest grasp axis (the
    two fingers are alike: 0-90)."""
    plan = plan_grasp(scene.object_vertices(name), scene.object_com(name), scene.tcp_yaw(),
                      ExpertConfig())
    error = np.degrees(plan.yaw - scene.tcp_yaw()) % 180.0
    return round(float(min(error, 180.0 - error)), 1)


def release_pose(scene: Scene, task: StackTask, up_at_start: np.ndarray) -> dict:
    """The top object's pose against the bottom one's, now."""
    offset = scene.object_com(task.top)[:2] - scene.object_com(task.bottom)[:2]
    dof = scene.object_dof[task.top]  # a free joint: linear velocity first
    return {"offset_mm": round(float(np.linalg.norm(offset)) * 1000, 1),
            "tilt_deg": _tilt(scene, task.top, up_at_start),
            "speed_mm_s": round(float(np.linalg.norm(scene.data.qvel[dof: dof + 3])) * 1000, 1)}


def episode(env: RGBStackingEnv, policy, task: StackTask, seed: int) -> dict:
    """One single stack: its first release over the bottom object (or none) and its outcome."""
    obs, info = env.reset(seed=seed, options={"task": task})
    policy.reset(task)
    scene = env.scene
    up_at_start, held, release, lifted_tilt = _up(scene, task.top), False, None, None
    closed_yaw_error = None
    start_height = scene.object_com(task.top)[2]
    bottom = {scene.object_geom[task.bottom]}
    for step in range(env.config.max_steps):
        action = act_checked(policy, obs, step)
        if closed_yaw_error is None and action[4] > 0:
            closed_yaw_error = grasp_yaw_error(scene, task.top)
        obs, _, terminated, truncated, info = env.step(action)
        holding = scene.grasped_object() == task.top
        if (lifted_tilt is None and holding
                and scene.object_com(task.top)[2] > start_height + LIFTED):
            lifted_tilt = _tilt(scene, task.top, up_at_start)
        if (release is None and held and not holding
                and scene.touching(scene.object_geom[task.top], bottom)):
            release = release_pose(scene, task, up_at_start) | {"step": step + 1}
        held = holding
        if terminated or truncated:
            break
    return {"success": bool(info["success"]), "release": release, "lifted_tilt_deg": lifted_tilt,
            "grasp_yaw_error_deg": closed_yaw_error}


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return round(float(np.median(values)), 1) if values else None


def run(policy_spec: str, task: StackTask, object_set: str, episodes: int, steps: int) -> dict:
    env = RGBStackingEnv(object_set=object_set, max_steps=steps,
                         render_images=policy_spec != "scripted")
    policy = make_teacher(policy_spec)
    policy.bind(env)
    runs = [episode(env, policy, task, EVAL_SEED + i) for i in range(episodes)]
    env.close()
    cell = {"policy": policy_spec, "set": object_set, "episodes": episodes,
            "successes": sum(r["success"] for r in runs),
            "released_over_bottom": sum(r["release"] is not None for r in runs)}
    for outcome, group in (("held", [r for r in runs if r["success"]]),
                           ("lost", [r for r in runs if not r["success"]])):
        cell[outcome] = {"releases": sum(r["release"] is not None for r in group)} | {
            key: _median([r["release"][key] for r in group if r["release"]])
            for key in ("offset_mm", "tilt_deg", "speed_mm_s")} | {
            "lifted_tilt_deg": _median([r["lifted_tilt_deg"] for r in group]),
            "grasp_yaw_error_deg": _median([r["grasp_yaw_error_deg"] for r in group])}
    return cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_single_stack_flags(parser)
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    start = time.time()
    task = StackTask.parse(args.task)
    cells = [run(spec, task, s, args.episodes, args.steps)
             for spec in args.policy for s in args.sets.split(",")]
    print(json.dumps({"task": args.task, "steps": args.steps, "cells": cells,
                      "seconds": round(time.time() - start, 1)}))
    parts = [f"{c['policy']} {c['set']}: {c['successes']}/{c['episodes']}, offset held "
             f"{c['held']['offset_mm']} / lost {c['lost']['offset_mm']} mm, tilt "
             f"{c['held']['tilt_deg']} / {c['lost']['tilt_deg']} deg (lifted "
             f"{c['held']['lifted_tilt_deg']} / {c['lost']['lifted_tilt_deg']}; wrist off the "
             f"grasp axis {c['held']['grasp_yaw_error_deg']} / "
             f"{c['lost']['grasp_yaw_error_deg']} deg)"
             for c in cells]
    print("summary: " + "; ".join(parts))


if __name__ == "__main__":
    main()
