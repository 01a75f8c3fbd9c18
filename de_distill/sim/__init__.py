"""MuJoCo simulation of the RGB-stacking benchmark (gymnasium API)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from de_distill import ENV_ID  # noqa: E402  (registered there)
from de_distill.sim.env import CONDITIONS, EnvConfig, RGBStackingEnv  # noqa: E402
from de_distill.sim.lift import ALL_LIFTS, LiftTask  # noqa: E402
from de_distill.sim.objects import COLOURS, OBJECT_SETS  # noqa: E402
from de_distill.sim.task import ALL_PAIRS, StackTask  # noqa: E402
from de_distill.sim.tasks import Task, parse_task  # noqa: E402

__all__ = [
    "ALL_LIFTS", "ALL_PAIRS", "COLOURS", "CONDITIONS", "ENV_ID", "OBJECT_SETS", "EnvConfig",
    "LiftTask", "RGBStackingEnv", "StackTask", "Task", "parse_task",
]
