"""Configuration of the monolithic baseline: the same network on raw RGB, no task input."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from de_distill.distill.configuration_executor import ExecutorConfig


@PreTrainedConfig.register_subclass("de_monolithic")
@dataclass
class MonolithicConfig(ExecutorConfig):
    """The paper's "standard" architecture: RGB views in, no dispatcher."""

    representation: str = "rgb"
    """Raw RGB camera images."""
    backend: str = "none"
    """No dispatcher."""
