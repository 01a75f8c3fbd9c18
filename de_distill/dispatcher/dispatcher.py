"""The dispatcher: task text and camera images in, executor call and reduced views out."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from de_distill.dispatcher.filters import check_edge_method, edge_filter, silhouette_filter
from de_distill.dispatcher.parsing import ExecutorCall, parse_task
from de_distill.dispatcher.representations import REPRESENTATIONS, check_representation, pack_view
from de_distill.dispatcher.segmentation import Segmenter, make_segmenter
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.scene import Scene


def reads_physics_only(backend: str, representation: str, edge_method: str) -> bool:
    """Whether views made so come from the physics alone (sim masks; silhouette edges or
    none): then no camera image is read, and a camera nobody recorded, or at a size nobody
    rendered, can be viewed."""
    with_edges = REPRESENTATIONS[representation][1]
    return backend == "sim" and (not with_edges or edge_method == "silhouette")


class Dispatcher:
    """Parses the task once, then turns every frame into the executor's per-camera views."""

    def __init__(self, segmenter: Segmenter, representation: str = "mask+edge",
                 edge_method: str = "canny") -> None:
        self.segmenter = segmenter
        self.representation = check_representation(representation)
        self.edge_method = check_edge_method(edge_method)
        self.call: ExecutorCall | None = None

    @property
    def reads_physics_only(self) -> bool:
        """Whether this dispatcher's views come from the physics alone
        (:func:`reads_physics_only`)."""
        return reads_physics_only(self.segmenter.name, self.representation, self.edge_method)

    def set_task(self, task: str | ExecutorCall) -> ExecutorCall:
        self.call = task if isinstance(task, ExecutorCall) else parse_task(task)
        return self.call

    def views(self, images: Mapping[str, np.ndarray],
              physics: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Per camera, the packed uint8 (H, W, 3) executor input for the current task."""
        if self.call is None:
            raise RuntimeError("call set_task() before views()")
        with_edges = REPRESENTATIONS[self.representation][1]
        if with_edges and self.edge_method == "silhouette":
            masks, foreground = self.segmenter.segment_foreground(images, self.call.args,
                                                                  physics)
            edges = {cam: silhouette_filter(labels) for cam, labels in foreground.items()}
        else:
            masks = self.segmenter.segment(images, self.call.args, physics)
            edges = {cam: edge_filter(rgb, self.edge_method) if with_edges else None
                     for cam, rgb in images.items()}
        return {cam: pack_view(self.representation, masks[cam], edges[cam]) for cam in images}


def _needs_empty_workspace(backend: str, edge_method: str) -> bool:
    """The colour backend's silhouette edges subtract each camera's empty-workspace image."""
    return backend == "color" and edge_method == "silhouette"


def check_fixed_cameras(backend: str, edge_method: str, cameras: tuple[str, ...],
                        fix: str) -> None:
    """Refuse, in one line ending with ``fix``, a camera on the hand where the views need an
    empty-workspace image per camera: a moving camera has none."""
    moving = [c for c in cameras if c not in CAMERA_NAMES]
    if moving and _needs_empty_workspace(backend, edge_method):
        raise ValueError(f"the {', '.join(moving)} camera moves with the hand, and the color "
                         f"backend's silhouette edges need a fixed camera's empty "
                         f"workspace: {fix}")


def scene_dispatcher(scene: Scene, backend: str, representation: str, edge_method: str,
                     cameras: tuple[str, ...]) -> Dispatcher:
    """The dispatcher of a policy acting in the simulator's ``scene``: the sim backend reads
    its physics; the colour backend, for silhouette edges, first takes one image of the empty
    workspace per camera - a fixed camera's calibration shot, no physics after that."""
    if backend == "sim":
        return Dispatcher(make_segmenter("sim", scene=scene), representation, edge_method)
    kwargs = {}
    check_fixed_cameras(backend, edge_method, cameras,
                        "use the sim backend (checkpoint:PATH#sim)")
    if _needs_empty_workspace(backend, edge_method):
        kwargs["empty"] = scene.render_empty(cameras)
    return Dispatcher(make_segmenter(backend, **kwargs), representation, edge_method)
