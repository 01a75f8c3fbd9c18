"""Hand-placed scene states for tests."""

import mujoco
import numpy as np

from de_distill.sim.env import RGBStackingEnv

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def place(env: RGBStackingEnv, name: str, xyz, quat=IDENTITY) -> None:
    env.scene.set_object_pose(name, np.asarray(xyz, dtype=float), np.asarray(quat, dtype=float))


def settle(env: RGBStackingEnv, seconds: float = 0.5) -> None:
    scene = env.scene
    mujoco.mj_step(scene.model, scene.data, nstep=int(seconds / scene.model.opt.timestep))


def park_hand(env: RGBStackingEnv, xyz=(0.6, 0.1, 0.26), yaw: float = 0.0) -> None:
    env.scene.set_hand_pose(np.asarray(xyz, dtype=float), yaw)


def stacked_cubes(env: RGBStackingEnv, top: str = "red", bottom: str = "blue") -> None:
    """Put ``top`` on ``bottom`` (cubes of 5 cm), the third cube aside, hand far above."""
    others = [c for c in ("red", "green", "blue") if c not in (top, bottom)]
    place(env, bottom, (0.6, 0.0, 0.0748))
    place(env, top, (0.6, 0.0, 0.1252))
    place(env, others[0], (0.6, -0.1, 0.0748))
    park_hand(env)
    settle(env)
