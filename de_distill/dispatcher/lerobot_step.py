"""The dispatcher as a LeRobot processor step: RGB camera frames and the task text in, the
executor's views out, inside a policy's saved pre-processor.

With it a D/E policy directory runs on raw camera frames wherever LeRobot runs a policy
(``lerobot-eval``, ``lerobot-record --policy.path``): the step parses each sample's task
(``batch["task"]``, "stack green on red") and segments its images with the colour backend,
which needs no physics. Frames that already are views (every value within ``VIEW_TOLERANCE``
of 0 or 1: a rendered dataset in ``lerobot-train``, or ``--env.representation=mask+edge``)
pass through unchanged, so training and inference share one saved pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.configs.types import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import ProcessorStep, ProcessorStepRegistry

from de_distill.dispatcher.dispatcher import Dispatcher
from de_distill.dispatcher.filters import check_edge_method
from de_distill.dispatcher.representations import check_representation
from de_distill.dispatcher.segmentation import make_segmenter

STEP_NAME = "de_distill_dispatcher"
"""The step's name in a saved ``policy_preprocessor.json``."""
VIEW_TOLERANCE = 0.1
"""A frame whose every value lies this close to 0 or 1 is a view already (lossy video coding
of a view stays within it; camera images have mid-tones)."""


@ProcessorStepRegistry.register(STEP_NAME)
@dataclass
class DispatcherStep(ProcessorStep):
    """Turns ``observation.images.<camera>`` RGB frames into executor views for the task."""

    cameras: list[str] = field(default_factory=list)
    """Camera keys ``observation.images.<camera>`` the executor reads."""
    image_size: int = 64
    """Side of the square frames the executor was trained on."""
    representation: str = "mask+edge"
    """Dispatcher representation the executor was trained on."""
    edge_method: str = "canny"
    """How the edge channel is made (``silhouette`` needs ``empty``: see ``calibrate``)."""

    def __post_init__(self) -> None:
        check_representation(self.representation)
        check_edge_method(self.edge_method)
        self.empty: dict[str, np.ndarray] = {}
        self._dispatchers: dict[str, Dispatcher] = {}

    def get_config(self) -> dict[str, Any]:
        return {"cameras": list(self.cameras), "image_size": self.image_size,
                "representation": self.representation, "edge_method": self.edge_method}

    def calibrate(self, empty: dict[str, np.ndarray]) -> None:
        """Store, per camera, an RGB (H, W, 3) uint8 image of the empty workspace: silhouette
        edges are the outlines of what differs from it (saved with the processor)."""
        self.empty = {cam: np.ascontiguousarray(empty[cam], dtype=np.uint8)
                      for cam in self.cameras}
        self._dispatchers.clear()

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {f"empty.{cam}": torch.from_numpy(image) for cam, image in self.empty.items()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.calibrate({key.removeprefix("empty."): value.numpy() for key, value in state.items()})

    def transform_features(self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
                           ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features  # views have the frames' shape

    def _dispatcher(self, task: str) -> Dispatcher:
        if task not in self._dispatchers:
            if self.edge_method == "silhouette" and not self.empty:
                raise ValueError("this D/E policy's silhouette edges need an image of the "
                                 "empty workspace per camera, and its processor holds none: "
                                 "save it with de-distill (which calibrates in the simulator)")
            segmenter = make_segmenter("color", **({"empty": self.empty} if self.empty else {}))
            self._dispatchers[task] = Dispatcher(segmenter, self.representation,
                                                 self.edge_method)
            self._dispatchers[task].set_task(task)
        return self._dispatchers[task]

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        observation = dict(transition.get(TransitionKey.OBSERVATION) or {})
        keys = [f"observation.images.{cam}" for cam in self.cameras]
        missing = [key for key in keys if key not in observation]
        if missing:
            raise ValueError(f"the D/E policy reads {', '.join(keys)}; the observation lacks "
                             f"{', '.join(missing)}: rename the cameras (--rename_map)")
        frames = {key: observation[key] for key in keys}
        if all(_is_view(frame) for frame in frames.values()):
            return transition
        batched = frames[keys[0]].ndim == 4
        stacked = {key: frame if batched else frame.unsqueeze(0) for key, frame in frames.items()}
        tasks = _tasks(transition, len(stacked[keys[0]]))
        for key, frame in stacked.items():
            if tuple(frame.shape[-3:]) != (3, self.image_size, self.image_size):
                raise ValueError(f"{key} is {tuple(frame.shape[-3:])}; the D/E policy reads "
                                 f"(3, {self.image_size}, {self.image_size}) RGB frames: give "
                                 f"{self.image_size}x{self.image_size} images (e.g. "
                                 f"--env.image_size={self.image_size})")
        views = {key: torch.empty_like(frame, dtype=torch.float32)
                 for key, frame in stacked.items()}
        pairs = list(zip(self.cameras, keys, strict=True))
        for b, task in enumerate(tasks):
            sample = self._dispatcher(task).views({cam: _to_uint8(stacked[key][b])
                                                   for cam, key in pairs})
            for cam, key in pairs:
                views[key][b] = torch.from_numpy(sample[cam]).permute(2, 0, 1).float() / 255.0
        for key in keys:
            observation[key] = views[key] if batched else views[key][0]
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = observation
        return new


def _is_view(frame: torch.Tensor) -> bool:
    values = frame.float()
    if frame.dtype == torch.uint8:
        values = values / 255.0
    return bool(torch.all(torch.minimum(values, 1.0 - values).abs() <= VIEW_TOLERANCE))


def _to_uint8(frame: torch.Tensor) -> np.ndarray:
    """(3, H, W) float in [0, 1] or uint8 -> (H, W, 3) uint8."""
    if frame.dtype != torch.uint8:
        frame = (frame.float().clamp(0, 1) * 255.0).round().to(torch.uint8)
    return np.ascontiguousarray(frame.permute(1, 2, 0).cpu().numpy())


def _tasks(transition: EnvTransition, batch: int) -> list[str]:
    task = (transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}).get("task")
    if task is None:
        raise ValueError("the D/E policy's dispatcher needs the task text (batch['task'], e.g. "
                         "'stack green on red'); give the env or the recording a task")
    tasks = [task] * batch if isinstance(task, str) else list(task)
    if len(tasks) != batch:
        raise ValueError(f"{len(tasks)} task texts for a batch of {batch} frames")
    return tasks
