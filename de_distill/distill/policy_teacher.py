"""Students (and the shipped pretrained policy) acting as teachers in the simulator."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import torch

from de_distill.dispatcher import (
    Dispatcher,
    make_segmenter,
    reads_physics_only,
    scene_dispatcher,
)
from de_distill.distill.ensemble import ExecutorEnsemble, parse_ensemble
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.scene import Scene
from de_distill.sim.tasks import Task, parse_task
from de_distill.teachers.base import Teacher

PRETRAINED_DIR = Path(__file__).resolve().parent.parent / "teachers" / "weights" / \
    "monolithic_red_on_blue"
"""The shipped monolithic red-on-blue policy (see its MODEL_CARD.md)."""


class StudentTeacher(Teacher):
    """A trained executor or monolithic policy behind the Teacher interface.

    Executors see the dispatcher's views of the current task (so they do any pair);
    monolithic policies see raw RGB and ignore the task.
    """

    def __init__(self, policy: ExecutorPolicy | ExecutorEnsemble,
                 backend: str | None = None) -> None:
        self.policy = policy.eval()
        cfg = policy.config
        self.name = policy.name
        self.trained_task = parse_task(cfg.trained_task)
        self.backend = backend or cfg.backend
        self.uses_dispatcher = cfg.representation != "rgb"
        self._env: RGBStackingEnv | None = None
        self._dispatcher: Dispatcher | None = None
        self._view_scene: Scene | None = None

    def bind(self, env: RGBStackingEnv) -> None:
        self._env = env.unwrapped

    def reset(self, task: Task) -> None:
        self.policy.reset()
        if not self.uses_dispatcher:
            return
        cfg = self.policy.config
        if self._env is None:
            if self.backend == "sim" or cfg.edge_method == "silhouette":
                raise RuntimeError(f"an executor with the {self.backend} backend and "
                                   f"{cfg.edge_method} edges needs bind(env)")
            self._dispatcher = Dispatcher(make_segmenter(self.backend), cfg.representation,
                                          cfg.edge_method)
        else:
            self._dispatcher = scene_dispatcher(self._scene_for_views(), self.backend,
                                                cfg.representation, cfg.edge_method,
                                                tuple(cfg.cameras))
        self._dispatcher.set_task(task.text)

    def _scene_for_views(self) -> Scene:
        """The scene the dispatcher renders from: the environment's own, or, for an executor
        of another image size, the same layout at the executor's size, its views rendered
        from the physics as ``render --image-size`` renders them for training."""
        scene, cfg = self._env.scene, self.policy.config
        if scene.image_size == cfg.image_size:
            return scene
        if not reads_physics_only(self.backend, cfg.representation, cfg.edge_method):
            raise ValueError(f"this executor reads {cfg.image_size}x{cfg.image_size} views and "
                             f"the environment renders {scene.image_size}x{scene.image_size}: "
                             f"only views from the physics alone (the sim backend, with "
                             f"silhouette edges or none) render at another size: use "
                             f"checkpoint:PATH#sim, or an environment made with "
                             f"image_size={cfg.image_size}")
        if self._view_scene is None or self._view_scene.layout != scene.layout:
            if self._view_scene is not None:
                self._view_scene.close()
            self._view_scene = Scene(scene.layout, cfg.image_size)
        return self._view_scene

    def inputs(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The policy's per-camera input images: dispatcher views, or raw RGB."""
        cameras = self.policy.config.cameras
        unseen = [c for c in cameras if c not in observation]
        if unseen and not (self.uses_dispatcher and self._dispatcher.reads_physics_only):
            raise ValueError(f"the observation has no {', '.join(unseen)} image; only views "
                             f"from the physics alone (the sim backend, with silhouette edges "
                             f"or none) see a camera nobody recorded: "
                             f"use checkpoint:PATH#sim, or an environment with cameras="
                             f"{tuple(cameras)}")
        images = {c: observation[c] for c in cameras if c in observation}
        if unseen:
            size = self.policy.config.image_size
            images = {c: images.get(c, np.zeros((size, size, 3), np.uint8))  # not read
                      for c in cameras}
        if self.uses_dispatcher:
            images = self._dispatcher.views(images, observation.get("physics"))
        return images

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        cams = self.policy.config.cameras
        images = self.inputs(observation)
        batch = {f"observation.images.{c}": torch.from_numpy(
            np.ascontiguousarray(images[c].transpose(2, 0, 1)))[None] for c in cams}
        batch["observation.state"] = torch.from_numpy(observation["state"])[None]
        return self.policy.select_action(batch)[0].numpy()


def load_policy(path: str | Path) -> ExecutorPolicy:
    """Load an executor or monolithic checkpoint directory (config.json + model.safetensors)."""
    from lerobot.configs.policies import PreTrainedConfig

    root = Path(path)
    if not (root / "config.json").is_file() or not (root / "model.safetensors").is_file():
        raise ValueError(f"{root} is not a de-distill checkpoint (config.json and "
                         "model.safetensors); give a RUN/best or RUN/last directory")
    from de_distill.distill import ARCHITECTURES

    classes = {policy.name: policy for _, policy in ARCHITECTURES.values()}  # registers types
    kind = PreTrainedConfig.from_pretrained(root).type
    if kind not in classes:
        raise ValueError(f"{root} holds a {kind!r} policy; use lerobot:{root} for LeRobot "
                         "policies")
    from safetensors import SafetensorError

    try:  # quiet: LeRobot prints a line per load, one per eval cell and worker
        with contextlib.redirect_stdout(io.StringIO()):
            return classes[kind].from_pretrained(root)
    except SafetensorError as exc:
        raise ValueError(f"{root / 'model.safetensors'} is not a readable safetensors file "
                         f"({exc}); restore the checkpoint or train it again") from None


def load_checkpoint(target: str, **kwargs) -> StudentTeacher:
    """``checkpoint:PATH[#backend]`` teacher."""
    path, _, backend = target.partition("#")
    return StudentTeacher(load_policy(path), backend or None)


def load_ensemble(target: str, **kwargs) -> StudentTeacher:
    """``ensemble:PATH+PATH[+...][#backend]`` teacher: the checkpoints acting as one."""
    paths, backend = parse_ensemble(target)
    return StudentTeacher(ExecutorEnsemble([load_policy(path) for path in paths]),
                          backend or None)


def pretrained_teacher() -> StudentTeacher:
    """The shipped monolithic policy that only knows "stack red on blue"."""
    if not (PRETRAINED_DIR / "model.safetensors").is_file():
        raise ValueError(f"the pretrained teacher's weights are missing from {PRETRAINED_DIR}; "
                         "reinstall de-distill or train one (see bench/pretrain_teacher.py)")
    return StudentTeacher(load_policy(PRETRAINED_DIR))
