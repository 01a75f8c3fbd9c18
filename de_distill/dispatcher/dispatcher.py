"""The dispatcher: task text and camera images in, executor call and reduced views out."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from de_distill.dispatcher.filters import edge_filter
from de_distill.dispatcher.parsing import ExecutorCall, parse_task
from de_distill.dispatcher.representations import REPRESENTATIONS, check_representation, pack_view
from de_distill.dispatcher.segmentation import Segmenter


class Dispatcher:
    """Parses the task once, then turns every frame into the executor's per-camera views."""

    def __init__(self, segmenter: Segmenter, representation: str = "mask+edge",
                 edge_method: str = "canny") -> None:
        self.segmenter = segmenter
        self.representation = check_representation(representation)
        self.edge_method = edge_method
        self.call: ExecutorCall | None = None

    def set_task(self, task: str | ExecutorCall) -> ExecutorCall:
        self.call = task if isinstance(task, ExecutorCall) else parse_task(task)
        return self.call

    def views(self, images: Mapping[str, np.ndarray],
              physics: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Per camera, the packed uint8 (H, W, 3) executor input for the current task."""
        if self.call is None:
            raise RuntimeError("call set_task() before views()")
        masks = self.segmenter.segment(images, self.call.args, physics)
        with_edges = REPRESENTATIONS[self.representation][1]
        return {
            cam: pack_view(self.representation, masks[cam],
                           edge_filter(rgb, self.edge_method) if with_edges else None)
            for cam, rgb in images.items()
        }
