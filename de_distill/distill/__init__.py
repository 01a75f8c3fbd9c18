"""Student networks, behaviour cloning and RL fine-tuning."""

from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.configuration_monolithic import MonolithicConfig
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.modeling_monolithic import MonolithicPolicy

POLICY_CLASSES = {"executor": ExecutorPolicy, "monolithic": MonolithicPolicy}
"""Student architectures by ``--arch`` name."""

__all__ = ["POLICY_CLASSES", "ExecutorConfig", "ExecutorPolicy", "MonolithicConfig",
           "MonolithicPolicy"]
