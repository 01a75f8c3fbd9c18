"""LeRobot processors of the D/E executor: what ``lerobot-train`` and ``lerobot-eval`` run
around the network (found by LeRobot's naming convention, ``processor_<x>`` beside
``configuration_<x>``).

Pre-processor: the dispatcher (RGB frames + task text -> the executor's views; views pass
through, see ``de_distill.dispatcher.lerobot_step``) -> rename -> batch -> device; the state is
standardised inside the policy (its buffers), so there is no normaliser. Post-processor: the
action back to the CPU.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from lerobot.configs.policies import PreTrainedConfig
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
    make_policy_processor_pipelines,
)

from de_distill.dispatcher.lerobot_step import DispatcherStep


def make_de_executor_pre_post_processors(
    config: PreTrainedConfig, dataset_stats: dict | None = None,
) -> tuple[PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
           PolicyProcessorPipeline[PolicyAction, PolicyAction]]:
    """The student's pre- and post-processor (``dataset_stats`` are the policy's own
    buffers, set when LeRobot builds it, not a processor step)."""
    steps = [RenameObservationsProcessorStep(rename_map={}), AddBatchDimensionProcessorStep(),
             DeviceProcessorStep(device=config.device)]
    if config.representation != "rgb":
        steps.insert(0, dispatcher_step(config))
    return make_policy_processor_pipelines(input_steps=steps,
                                           output_steps=[DeviceProcessorStep(device="cpu")])


def dispatcher_step(config: PreTrainedConfig) -> DispatcherStep:
    """The executor's dispatcher as a processor step; silhouette edges are calibrated on the
    simulator's empty workspace (the benchmark's cameras; another set-up calibrates again)."""
    step = DispatcherStep(cameras=list(config.cameras), image_size=config.image_size,
                          representation=config.representation, edge_method=config.edge_method)
    if config.edge_method == "silhouette":
        step.calibrate(_empty_workspace(tuple(config.cameras), config.image_size))
    return step


@cache
def _empty_workspace(cameras: tuple[str, ...], image_size: int) -> dict:
    from de_distill.sim.env import RGBStackingEnv

    env = RGBStackingEnv(cameras=cameras, image_size=image_size)
    try:
        env.reset(seed=0)
        return env.scene.render_empty(cameras)
    finally:
        env.close()
