"""Student networks, behaviour cloning and RL fine-tuning.

The policy classes load on first use (PEP 562), so ``de_distill.distill.choices`` and the
CLI's flag parsing do not pay for importing torch.
"""

from __future__ import annotations

import importlib

_CLASSES = {"ExecutorConfig": "configuration_executor", "ExecutorPolicy": "modeling_executor",
            "MonolithicConfig": "configuration_monolithic",
            "MonolithicPolicy": "modeling_monolithic"}
_ARCHITECTURE_CLASSES = {"executor": ("ExecutorConfig", "ExecutorPolicy"),
                         "monolithic": ("MonolithicConfig", "MonolithicPolicy")}

__all__ = ["ARCHITECTURES", "register_policy_types", *_CLASSES]


def register_policy_types() -> None:
    """Import the config classes, which registers ``de_executor`` and ``de_monolithic`` with
    LeRobot's ``PreTrainedConfig``, and the dispatcher's processor step: call before reading a
    checkpoint's config.json or processors."""
    for arch in _ARCHITECTURE_CLASSES.values():
        __getattr__(arch[0])
    importlib.import_module("de_distill.dispatcher.lerobot_step")  # their pre-processor's step


def __getattr__(name: str):
    if name in _CLASSES:
        return getattr(importlib.import_module(f"{__name__}.{_CLASSES[name]}"), name)
    if name == "ARCHITECTURES":
        from de_distill.distill.choices import ARCHITECTURE_NAMES

        # The student architectures, config and policy class, by ``--arch`` name (the
        # policies' LeRobot type is their ``name``: ``de_executor``, ``de_monolithic``).
        return {arch: tuple(__getattr__(cls) for cls in _ARCHITECTURE_CLASSES[arch])
                for arch in ARCHITECTURE_NAMES}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
