"""de-distill: hindsight transfer of robot policies into Dispatcher/Executor controllers."""

__version__ = "0.1.0"

ENV_ID = "de_distill/RGBStacking-v0"
"""The gymnasium id of the RGB-stacking environment, registered by ``import de_distill``
(as gym_aloha and gym_pusht register theirs); the simulator loads on ``gym.make``."""
LEROBOT_ENV_ID = "de_distill/LeRobotRGBStacking-v0"
"""The same benchmark in LeRobot's observation conventions (``lerobot-eval
--env.type=rgb_stacking``, ``de_distill.eval.lerobot_env``)."""


def _register_env() -> None:
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="de_distill.sim.env:RGBStackingEnv")
    if LEROBOT_ENV_ID not in gym.registry:
        gym.register(id=LEROBOT_ENV_ID,
                     entry_point="de_distill.eval.lerobot_env:LeRobotStackingEnv")


_register_env()
