"""Any LeRobot ``PreTrainedPolicy`` directory as a teacher: ``--teacher lerobot:PATH``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from de_distill.sim.task import StackTask
from de_distill.sim.tasks import Task
from de_distill.teachers.base import LOADERS, Teacher

IMAGE_PREFIX = "observation.images."
DEFAULT_KEYS = {"observation.state": "state", "observation.physics": "physics"}
"""Policy input feature -> our observation key (cameras map by name)."""


def parse_spec(target: str) -> tuple[str, dict[str, str]]:
    """``PATH`` or ``PATH#policy_key=obs_key,...`` into the path and the key mapping."""
    path, _, mapping = target.partition("#")
    keys = {}
    for item in filter(None, mapping.split(",")):
        policy_key, sep, obs_key = item.partition("=")
        if not sep:
            raise ValueError(f"bad key mapping {item!r}; write policy_key=observation_key")
        keys[policy_key.strip()] = obs_key.strip()
    return path, keys


class LeRobotPolicyTeacher(Teacher):
    """Runs a LeRobot policy (loaded with ``from_pretrained`` plus its saved processors)."""

    def __init__(self, path: str, keys: dict[str, str] | None = None, device: str = "cpu"):
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        root = Path(path)
        if not (root / "config.json").is_file():
            raise ValueError(f"lerobot:{path}: no config.json; give a directory written by a "
                             "LeRobot policy's save_pretrained (e.g. .../pretrained_model)")
        try:
            self.config = PreTrainedConfig.from_pretrained(root)
            self.policy = get_policy_class(self.config.type).from_pretrained(root).to(device)
        except Exception as exc:
            raise ValueError(f"lerobot:{path}: cannot load the policy "
                             f"({type(exc).__name__}: {exc})") from None
        self.policy.eval()
        if (root / "policy_preprocessor.json").is_file():
            self.pre, self.post = make_pre_post_processors(self.config, pretrained_path=str(root))
        else:
            self.pre = self.post = None
        action = self.config.output_features.get("action")
        if action is None or tuple(action.shape) != (5,):
            shape = None if action is None else tuple(action.shape)
            raise ValueError(f"lerobot:{path}: the policy's action has shape {shape}; the "
                             "simulator needs 5 values [vx, vy, vz, wz, grip]")
        self.keys = dict(DEFAULT_KEYS)
        for name in self.config.input_features:
            if name.startswith(IMAGE_PREFIX):
                self.keys.setdefault(name, name[len(IMAGE_PREFIX):])
        self.keys.update(keys or {})
        self.device = device
        self.name = f"lerobot:{self.config.type}"
        self.trained_task = None
        self._task: Task = StackTask()

    def reset(self, task: Task) -> None:
        self._task = task
        self.policy.reset()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        import torch

        batch = {}
        for name in self.config.input_features:
            key = self.keys.get(name)
            if key not in observation:
                raise ValueError(
                    f"policy input {name!r} has no observation (have {sorted(observation)}); "
                    f"map it: lerobot:PATH#{name}=OBSERVATION_KEY")
            value = torch.as_tensor(np.asarray(observation[key]))
            if key == "state":  # trained before the wrist load: the leading components
                value = value[:self.config.input_features[name].shape[0]]
            if name.startswith(IMAGE_PREFIX):  # HWC uint8 -> CHW float in [0, 1]
                value = value.permute(2, 0, 1).float() / 255.0
            batch[name] = value.float().unsqueeze(0).to(self.device)
        batch["task"] = [self._task.text]
        with torch.no_grad():
            if self.pre is not None:
                batch = self.pre(batch)
            action = self.policy.select_action(batch)
            if self.post is not None:
                action = self.post(action)
        return action.reshape(-1).cpu().numpy().astype(np.float32)


def _load(target: str, **kwargs) -> LeRobotPolicyTeacher:
    path, keys = parse_spec(target)
    return LeRobotPolicyTeacher(path, keys, **kwargs)


LOADERS["lerobot"] = _load
