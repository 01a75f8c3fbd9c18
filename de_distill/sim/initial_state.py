"""An episode's initial state: the hand and the objects at random poses, the objects dropped
into the basket and settled; stacks built into it on request (programs' switch points)."""

from __future__ import annotations

import mujoco
import numpy as np

from de_distill.sim.arena import BASKET_CENTRE, prop_rgba
from de_distill.sim.objects import RGBA
from de_distill.sim.scene import Scene

FLOOR_HEIGHT = float(BASKET_CENTRE[2])
"""Height of the basket's floor (m)."""


def sample_initial_state(scene: Scene, rng: np.random.Generator, *, hand_high: float,
                         recolored: tuple[str, ...], settle_time: float) -> None:
    """Hand at a random pose below ``hand_high``, every object dropped at a random pose on a
    free spot (from above the others where none is free), ``recolored`` objects yellow."""
    m, d = scene.model, scene.data
    mujoco.mj_resetData(m, d)
    hand = np.array([rng.uniform(0.5, 0.7), rng.uniform(-0.14, 0.14),
                     rng.uniform(0.22, hand_high)])
    scene.set_hand_pose(hand, rng.uniform(-np.pi / 4, np.pi / 4))
    placed: list[tuple[np.ndarray, float]] = []
    for name in scene.object_names:
        quat = uniform_quaternion(rng)
        scene.set_object_pose(name, np.zeros(3), quat)
        mujoco.mj_kinematics(m, d)
        verts = scene.object_vertices(name) - scene.object_pos(name)
        radius = float(np.linalg.norm(verts[:, :2], axis=1).max())
        lift = 0.0
        for _ in range(200):
            xy = np.array([rng.uniform(0.5, 0.7), rng.uniform(-0.1, 0.1)])
            if all(np.linalg.norm(xy - p) > radius + r + 0.005 for p, r in placed):
                break
        else:  # no free spot: drop it from above the others
            lift = 0.08 * len(placed)
        placed.append((xy, radius))
        z = FLOOR_HEIGHT + 0.005 - verts[:, 2].min() + lift
        scene.set_object_pose(name, np.array([xy[0], xy[1], z]), quat)
    for name in scene.object_names:
        m.geom_rgba[scene.object_geom[name]] = \
            RGBA["yellow"] if name in recolored else prop_rgba(name)
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    settle(scene, settle_time)


def settle(scene: Scene, max_time: float) -> None:
    """Let the props come to rest (at most ``max_time`` seconds), the gripper held in place."""
    m, d = scene.model, scene.data
    mujoco.mj_forward(m, d)
    chunk = 20
    for _ in range(int(max_time / m.opt.timestep) // chunk):
        mujoco.mj_step(m, d, nstep=chunk)
        if max(scene.object_speed(n) for n in scene.object_names) < 1e-2:
            break
    mujoco.mj_forward(m, d)


def build_stack(scene: Scene, top: str, bottom: str, settle_time: float) -> None:
    """Put ``top``, in the pose it rests in, centred on ``bottom``; settle."""
    top_v, bottom_v = scene.object_vertices(top), scene.object_vertices(bottom)
    xyz = scene.object_pos(top)
    xyz[:2] = bottom_v[:, :2].mean(0) + xyz[:2] - top_v[:, :2].mean(0)
    xyz[2] += bottom_v[:, 2].max() - top_v[:, 2].min() + 0.002
    adr = scene.object_qpos[top]
    scene.set_object_pose(top, xyz, scene.data.qpos[adr + 3: adr + 7].copy())
    settle(scene, settle_time)


RELEASE_GAP = 0.02
"""Height of the TCP above a just-released object's top (m)."""


def release_above(scene: Scene, name: str, rng: np.random.Generator, settle_time: float) -> None:
    """Put the open hand just above ``name``, centred, at a random yaw, as it is right after
    releasing it; settle."""
    top = scene.object_vertices(name)
    pos = np.array([*top[:, :2].mean(0), top[:, 2].max() + RELEASE_GAP])
    scene.set_hand_pose(pos, rng.uniform(-np.pi / 4, np.pi / 4))
    settle(scene, settle_time)


def uniform_quaternion(rng: np.random.Generator) -> np.ndarray:
    """A rotation drawn uniformly (a normalised 4-D Gaussian)."""
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)
