"""An episode's initial state: the hand and the objects at random poses, the objects dropped
into the basket and settled; stacks built into it on request (programs' switch points), the
last one toppled on request (where a dispatcher repeats a call whose stack fell)."""

from __future__ import annotations

import mujoco
import numpy as np

from de_distill.sim.arena import BASKET_CENTRE, prop_rgba
from de_distill.sim.grasp_axes import GRASP_ANGLES, narrowest_axes
from de_distill.sim.objects import RGBA
from de_distill.sim.scene import Scene
from de_distill.sim.task import StackTask, is_stacked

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


RELEASE_HEIGHTS = (-0.02, 0.025)
"""Range of the TCP's height above a just-released object's top (m): a call that switched
on success ends with the fingers still beside the object or just above it."""
RELEASE_OFFSET = 0.005
"""Largest horizontal offset of the TCP from a just-released object's centre (m)."""
RELEASE_STEP = 0.005
"""How far a drawn hand pose is raised while its fingers would touch something (m)."""


def release_above(scene: Scene, name: str, rng: np.random.Generator, settle_time: float) -> None:
    """Put the open hand where a call that switched on success leaves it: over ``name``'s
    centre within a few mm, closing across the object's narrowest section (the way it was
    held), the TCP drawn from beside the object's top to just above it and raised where the
    fingers would touch anything; settle."""
    verts = scene.object_vertices(name)
    pos = np.array([*verts[:, :2].mean(0) + rng.uniform(-RELEASE_OFFSET, RELEASE_OFFSET, 2),
                    verts[:, 2].max() + rng.uniform(*RELEASE_HEIGHTS)])
    yaw = grasp_yaw(verts, rng)
    while True:
        scene.set_hand_pose(pos, yaw)
        mujoco.mj_forward(scene.model, scene.data)
        if not hand_touches(scene):
            break
        pos[2] += RELEASE_STEP
    settle(scene, settle_time)


TOPPLE_TILT_DEG = (60.0, 110.0)
"""Range of the turn about a horizontal axis that tips a toppled object over (degrees)."""
TOPPLE_DISTANCE = (0.03, 0.09)
"""Range of a toppled object's horizontal distance from the centre of the one it fell off (m)."""


def topple(scene: Scene, name: str, beside: str, rng: np.random.Generator,
           settle_time: float, tries: int = 20) -> None:
    """Tip ``name`` off ``beside`` the way a placement that did not hold falls: turned over
    about a horizontal axis, put down a few cm from ``beside``'s centre on the side it fell
    to, raised where it would penetrate anything; settled. Drawn again while it still rests
    on ``beside``; a RuntimeError after ``tries`` draws."""
    adr = scene.object_qpos[name]
    upright = scene.data.qpos[adr + 3: adr + 7].copy()
    base = scene.get_state()
    for _ in range(tries):
        scene.set_state(base)
        angle = rng.uniform(0.0, 2 * np.pi)
        away = np.array([np.cos(angle), np.sin(angle), 0.0])
        tilt = np.deg2rad(rng.uniform(*TOPPLE_TILT_DEG))
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, np.cross([0.0, 0.0, 1.0], away), tilt)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, turn, upright)
        pos = scene.object_pos(beside)
        pos[:2] += away[:2] * rng.uniform(*TOPPLE_DISTANCE)
        scene.set_object_pose(name, pos, quat)
        mujoco.mj_kinematics(scene.model, scene.data)
        pos[2] += FLOOR_HEIGHT + 0.003 - scene.object_vertices(name)[:, 2].min()
        for _ in range(100):  # at most 0.5 m up
            scene.set_object_pose(name, pos, quat)
            mujoco.mj_forward(scene.model, scene.data)
            if not penetrates(scene, scene.object_geom[name]):
                break
            pos[2] += RELEASE_STEP
        settle(scene, settle_time)
        if not is_stacked(scene, StackTask(name, beside), ignore_robot=True):
            return
    raise RuntimeError(f"{name} still stands on {beside} after {tries} topples")


def penetrates(scene: Scene, geom: int) -> bool:
    """Whether ``geom`` penetrates any other geom."""
    con = scene.data.contact
    n = scene.data.ncon
    return bool(np.any(((con.geom1[:n] == geom) | (con.geom2[:n] == geom)) & (con.dist[:n] < 0)))


def grasp_yaw(vertices: np.ndarray, rng: np.random.Generator, tolerance: float = 0.004) -> float:
    """A wrist yaw whose closing direction crosses the narrowest horizontal section of an
    object with these vertices; one drawn at random where several are within ``tolerance``
    (m) of the narrowest (a cube has two)."""
    _, narrowest = narrowest_axes(vertices, GRASP_ANGLES, tolerance)
    return float(rng.choice(GRASP_ANGLES[narrowest]))


def hand_touches(scene: Scene) -> bool:
    """Whether any part of the hand penetrates an object or the basket."""
    con = scene.data.contact
    n = scene.data.ncon
    robot = np.isin(con.geom1[:n], list(scene.robot_geoms)) \
        != np.isin(con.geom2[:n], list(scene.robot_geoms))
    return bool(np.any(robot & (con.dist[:n] < 0)))


def uniform_quaternion(rng: np.random.Generator) -> np.ndarray:
    """A rotation drawn uniformly (a normalised 4-D Gaussian)."""
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)
