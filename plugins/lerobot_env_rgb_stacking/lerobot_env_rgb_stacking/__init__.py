"""LeRobot plug-in: importing it registers ``--env.type=rgb_stacking`` (see
``de_distill.eval.lerobot_env``) and prints de-distill's input errors as one line."""

from de_distill.eval.lerobot_env import LeRobotStackingEnv, RGBStackingEnvConfig
from de_distill.plugin_errors import install_one_line_errors

install_one_line_errors()

__all__ = ["LeRobotStackingEnv", "RGBStackingEnvConfig"]
