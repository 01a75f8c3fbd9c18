"""Student networks, behaviour cloning and RL fine-tuning."""

from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.configuration_monolithic import MonolithicConfig
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.modeling_monolithic import MonolithicPolicy

ARCHITECTURES = {"executor": (ExecutorConfig, ExecutorPolicy),
                 "monolithic": (MonolithicConfig, MonolithicPolicy)}
"""The student architectures, config and policy class, by ``--arch`` name (the policies'
LeRobot type is their ``name``: ``de_executor``, ``de_monolithic``)."""

__all__ = ["ARCHITECTURES", "ExecutorConfig", "ExecutorPolicy", "MonolithicConfig",
           "MonolithicPolicy"]
