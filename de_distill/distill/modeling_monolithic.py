"""The monolithic baseline as a LeRobot ``PreTrainedPolicy`` (the executor's network on RGB)."""

from __future__ import annotations

from de_distill.distill.configuration_monolithic import MonolithicConfig
from de_distill.distill.modeling_executor import ExecutorPolicy


class MonolithicPolicy(ExecutorPolicy):
    """Same trunk and losses as the executor; its cameras carry raw RGB."""

    config_class = MonolithicConfig
    name = "de_monolithic"
