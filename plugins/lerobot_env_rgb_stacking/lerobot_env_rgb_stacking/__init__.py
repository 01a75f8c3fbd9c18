"""LeRobot plug-in: importing it registers ``--env.type=rgb_stacking`` (see
``de_distill.eval.lerobot_env``)."""

from de_distill.eval.lerobot_env import LeRobotStackingEnv, RGBStackingEnvConfig

__all__ = ["LeRobotStackingEnv", "RGBStackingEnvConfig"]
