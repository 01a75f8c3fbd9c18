"""MuJoCo simulation of the RGB-stacking benchmark (gymnasium API)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import gymnasium as gym  # noqa: E402

from de_distill.sim.env import CONDITIONS, EnvConfig, RGBStackingEnv  # noqa: E402
from de_distill.sim.objects import COLOURS, OBJECT_SETS  # noqa: E402
from de_distill.sim.task import ALL_PAIRS, StackTask  # noqa: E402

ENV_ID = "de_distill/RGBStacking-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="de_distill.sim.env:RGBStackingEnv")

__all__ = [
    "ALL_PAIRS", "COLOURS", "CONDITIONS", "ENV_ID", "OBJECT_SETS", "EnvConfig", "RGBStackingEnv",
    "StackTask",
]
