"""The RGB-stacking benchmark as a LeRobot environment: ``lerobot-eval --env.type=rgb_stacking``.

:class:`RGBStackingEnvConfig` is LeRobot's ``EnvConfig`` for it (registered under
``rgb_stacking`` when this module is imported: the ``lerobot_env_rgb_stacking`` plug-in
distribution imports it, and LeRobot's scripts import that by its name);
:class:`LeRobotStackingEnv` is the gymnasium environment LeRobot steps, in its conventions:
``pixels/<camera>`` uint8 HWC images (RGB, or the dispatcher's views of the task with
``representation``), ``agent_pos`` the proprioceptive state (``STATE_NAMES``),
``info["is_success"]`` the benchmark's success criterion as a Python bool, and the task text
as ``task`` and ``task_description``. An episode seeded ``s`` starts where ``de-distill eval
--seed s``'s does, so the two evaluations can be compared on the same seeds.
"""

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from de_distill import LEROBOT_ENV_ID
from de_distill.dispatcher import Dispatcher, check_fixed_cameras, scene_dispatcher
from de_distill.dispatcher.filters import check_edge_method
from de_distill.dispatcher.representations import check_representation
from de_distill.dispatcher.segmentation import SEGMENTERS
from de_distill.sim.arena import ALL_CAMERAS, CAMERA_NAMES
from de_distill.sim.env import STATE_NAMES, RGBStackingEnv, check_condition
from de_distill.sim.objects import check_object_set
from de_distill.sim.tasks import parse_task

RGB = "rgb"
"""``representation`` for the cameras' own images (a monolithic policy)."""


def _check(representation: str, backend: str) -> None:
    if representation != RGB:
        check_representation(representation)
        if backend not in SEGMENTERS:
            raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(SEGMENTERS)}")


class LeRobotStackingEnv(gym.Env):
    """One task's episodes (a pair's stacking or a lift) with LeRobot's observation and info
    keys."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, task: str = "red-on-blue", object_set: str = "cubes",
                 condition: str = "none", representation: str = RGB, backend: str = "color",
                 edge_method: str = "silhouette", image_size: int = 64,
                 cameras: tuple[str, ...] = CAMERA_NAMES, max_steps: int = 400,
                 render_mode: str = "rgb_array") -> None:
        _check(representation, backend)
        self.pair = parse_task(task)
        self.task = self.task_description = self.pair.text
        self.representation, self.backend = representation, backend
        self.edge_method = check_edge_method(edge_method)
        self.cameras = tuple(cameras)
        self.render_mode = render_mode
        self._env = RGBStackingEnv(object_set=check_object_set(object_set),
                                   condition=check_condition(condition), image_size=image_size,
                                   cameras=self.cameras, max_steps=max_steps)
        image = gym.spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.observation_space = gym.spaces.Dict({
            "pixels": gym.spaces.Dict({cam: image for cam in self.cameras}),
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (len(STATE_NAMES),), np.float32)})
        self.action_space = self._env.action_space
        self._dispatcher: Dispatcher | None = None

    def _observation(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        images = {cam: obs[cam] for cam in self.cameras}
        if self._dispatcher is not None:
            images = self._dispatcher.views(images, obs.get("physics"))
        return {"pixels": images, "agent_pos": obs["state"]}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)  # LeRobot's options (lerobot_new_rollout) concern it only
        obs, info = self._env.reset(seed=seed, options={"task": self.pair})
        if self.representation != RGB:
            self._dispatcher = scene_dispatcher(self._env.scene, self.backend,
                                                self.representation, self.edge_method,
                                                self.cameras)
            self._dispatcher.set_task(self.task)
        return self._observation(obs), {"is_success": False}

    def step(self, action):
        obs, reward, terminated, truncated, info = self._env.step(action)
        return (self._observation(obs), reward, terminated, truncated,
                {"is_success": bool(info["success"])})

    def render(self) -> np.ndarray:
        return self._env.render()

    def close(self) -> None:
        self._env.close()


@EnvConfig.register_subclass("rgb_stacking")
@dataclass
class RGBStackingEnvConfig(EnvConfig):
    """``--env.type=rgb_stacking``: one colour pair of the benchmark, any object set and
    scene condition, RGB or the dispatcher's views of the task."""

    task: str | None = "red-on-blue"
    """Colour pair, ``TOP-on-BOTTOM`` or ``stack TOP on BOTTOM``."""
    fps: int = 20
    """Control rate (the simulator's 20 Hz)."""
    object_set: str = "cubes"
    """Object set: ``cubes``, ``set1``..``set5``, ``train`` or ``heldout``."""
    condition: str = "none"
    """Scene variation of the robustness study."""
    representation: str = RGB
    """``rgb`` (camera images) or a dispatcher representation (``mask+edge``, ...): the
    observation a D/E executor sees."""
    backend: str = "color"
    """Segmentation backend of the dispatcher (with a representation other than ``rgb``)."""
    edge_method: str = "silhouette"
    """Edge map of the dispatcher's views (``silhouette``, as ``de-distill render`` makes
    them by default, ``canny``, ...): the one the policy was trained on."""
    image_size: int = 64
    """Side of the square camera images."""
    cameras: list[str] = field(default_factory=lambda: list(CAMERA_NAMES))
    """Cameras, each observed as ``pixels/<camera>`` (``observation.images.<camera>``): the
    benchmark's three, and ``wrist``, the hand's (not the benchmark's; its views of the task
    need the sim backend, or edges other than silhouette)."""
    episode_length: int = 400
    """Steps before an episode is cut off."""
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        parse_task(self.task or "")
        check_object_set(self.object_set)
        check_condition(self.condition)
        check_edge_method(self.edge_method)
        _check(self.representation, self.backend)
        unknown = set(self.cameras) - set(ALL_CAMERAS)
        if unknown or not self.cameras:
            raise ValueError(f"cameras {self.cameras}: choose from {', '.join(ALL_CAMERAS)}")
        if self.representation != RGB:
            check_fixed_cameras(self.backend, self.edge_method, tuple(self.cameras),
                                "pass --env.backend=sim")
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),)),
        } | {f"pixels/{cam}": PolicyFeature(type=FeatureType.VISUAL,
                                            shape=(self.image_size, self.image_size, 3))
             for cam in self.cameras}
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE} | {
            f"pixels/{cam}": f"{OBS_IMAGES}.{cam}" for cam in self.cameras}

    @property
    def package_name(self) -> str:
        return "de_distill"

    @property
    def gym_id(self) -> str:
        return LEROBOT_ENV_ID

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        return {"task": self.task, "object_set": self.object_set, "condition": self.condition,
                "representation": self.representation, "backend": self.backend,
                "edge_method": self.edge_method, "image_size": self.image_size,
                "cameras": tuple(self.cameras), "max_steps": self.episode_length,
                "max_episode_steps": self.episode_length}
