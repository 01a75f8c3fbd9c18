"""``de-distill render``: re-render a recorded dataset through the dispatcher."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from de_distill.datasets.features import IMAGE_PREFIX, LEROBOT_COLUMNS, PHYSICS, camera_names
from de_distill.datasets.reading import camera_frames, open_dataset, read_episode
from de_distill.datasets.recording import BackgroundDatasetWriter, is_dataset, read_metadata
from de_distill.dispatcher import Dispatcher, make_segmenter, parse_task, reads_physics_only
from de_distill.dispatcher.filters import AUTO_EDGES, check_edge_method
from de_distill.dispatcher.representations import REPRESENTATIONS, check_representation
from de_distill.dispatcher.segmentation import estimate_empty
from de_distill.locking import writes_output
from de_distill.sim.arena import ALL_CAMERAS, SceneLayout
from de_distill.sim.objects import object_spec
from de_distill.sim.scene import Scene

MIN_EPISODES_FOR_EMPTY = 10
"""Episodes the per-pixel median of the empty workspace needs (objects must have moved)."""
VIDEO_FOREGROUND_THRESHOLD = 40
"""The colour backend's foreground threshold on video-coded cameras (4:2:0 noise)."""


@dataclass
class RenderConfig:
    """How to re-render a dataset."""

    input: str
    """Source LeRobot dataset directory (any v3 dataset with RGB cameras)."""
    out: str
    """Output dataset directory."""
    representation: str = "mask+edge"
    """Executor input representation."""
    backend: str = "sim"
    """Segmentation backend: ``sim`` (our recordings), ``color`` or ``owlvit`` (any RGB)."""
    edges: str = AUTO_EDGES
    """Edge channel: ``canny`` of the whole image, or ``silhouette``, the outlines of the
    foreground only (sim: from the physics; color: against the empty workspace, estimated as
    the per-pixel median over the dataset's episodes - one camera set-up per dataset), or
    ``auto``: silhouette where the backend allows it, canny elsewhere (no background texture
    reaches the executor where it can be helped). The method used is recorded with the
    dataset."""
    task: str = ""
    """Task override; empty: each episode's own task."""
    owlvit_model: str = ""
    """Model directory or hub id for the ``owlvit`` backend."""
    image_size: int = 0
    """Side of the rendered views; 0: the source's camera size. Another size needs the sim
    backend with silhouette edges, which render the masks and outlines from the recorded
    physics at that size (an executor that sees more pixels than were recorded)."""
    extra_cameras: tuple[str, ...] = ()
    """Cameras the source did not record to view as well (``wrist``: the hand's camera),
    rendered from the recorded physics: the sim backend with silhouette edges only."""


class DatasetRenderer:
    """Re-renders every episode of a source dataset through the dispatcher."""

    def __init__(self, cfg: RenderConfig) -> None:
        check_representation(cfg.representation)
        self.cfg = cfg
        self.out = Path(cfg.out)
        if is_dataset(self.out):
            raise FileExistsError(f"{self.out} already holds a finished dataset; "
                                  "choose a new --out")
        self.source = open_dataset(cfg.input)
        self.cameras = camera_names(self.source.meta.features)
        if not self.cameras:
            raise ValueError(f"{cfg.input} has no camera features ({IMAGE_PREFIX}<name>); "
                             "the dispatcher needs RGB images")
        self.recorded = read_metadata(Path(cfg.input))
        if cfg.backend == "sim" and (PHYSICS not in self.source.meta.features
                                     or not self.recorded):
            raise ValueError(f"--backend sim needs the physics state and object ids that "
                             f"`de-distill collect` records; {cfg.input} has none: use "
                             "--backend color or owlvit")
        if cfg.backend == "owlvit" and not cfg.owlvit_model:
            raise ValueError("--backend owlvit needs --owlvit-model DIR (a model directory)")
        self.edges = self._edge_method()  # before the empty workspace is estimated
        if self.edges == "silhouette" and cfg.backend not in ("sim", "color"):
            raise ValueError(f"--edges silhouette needs the sim or color backend, which can tell "
                             f"the foreground from the background; {cfg.backend} cannot")
        recorded_side = int(self.source.meta.features[IMAGE_PREFIX + self.cameras[0]]["shape"][0])
        self.size = cfg.image_size or recorded_side
        self.physics_only = reads_physics_only(cfg.backend, cfg.representation, self.edges)
        if self.size != recorded_side and not self.physics_only:
            raise ValueError(f"--image-size {self.size} differs from the recorded "
                             f"{recorded_side}x{recorded_side} images: only --backend sim with "
                             f"silhouette edges (or no edge channel) renders views from the "
                             f"physics at another size (or leave --image-size out)")
        if self.size != recorded_side and self.size % 16:
            raise ValueError(f"--image-size must be a multiple of 16 (the executor halves it "
                             f"four times), got {self.size}")
        self.extra = self._extra_cameras()
        self.unread = np.zeros((self.size, self.size, 3), np.uint8)  # an extra camera's image
        self.override = parse_task(cfg.task) if cfg.task else None
        kwargs: dict = {"model": cfg.owlvit_model} if cfg.backend == "owlvit" else {}
        if cfg.backend == "color" and self.edges == "silhouette":
            if self.source.num_episodes < MIN_EPISODES_FOR_EMPTY:
                raise ValueError(f"--backend color --edges silhouette estimates the empty "
                                 f"workspace from at least {MIN_EPISODES_FOR_EMPTY} episodes; "
                                 f"{cfg.input} has {self.source.num_episodes}: use --edges canny")
            kwargs["empty"] = self._empty_workspace()
            if any(f["dtype"] == "video" for f in self.source.meta.features.values()):
                kwargs["foreground_threshold"] = VIDEO_FOREGROUND_THRESHOLD
        self._dispatcher = None if cfg.backend == "sim" else Dispatcher(
            make_segmenter(cfg.backend, **kwargs), cfg.representation, self.edges)
        self._scenes: dict[SceneLayout, Scene] = {}
        features = {k: dict(v) for k, v in self.source.meta.features.items()
                    if k not in LEROBOT_COLUMNS}
        for cam in (*self.cameras, *self.extra):  # an extra camera: like the first recorded
            view = dict(features.get(IMAGE_PREFIX + cam, features[IMAGE_PREFIX + self.cameras[0]]),
                        dtype="image", shape=(self.size, self.size, 3))
            view.pop("info", None)
            features[IMAGE_PREFIX + cam] = view
        self.features = features
        self.carried = [k for k in features if not k.startswith(IMAGE_PREFIX)]

    def _extra_cameras(self) -> tuple[str, ...]:
        extra = tuple(dict.fromkeys(self.cfg.extra_cameras))
        if not extra:
            return extra
        unknown = [c for c in extra if c not in ALL_CAMERAS]
        if unknown:
            raise ValueError(f"--extra-cameras {','.join(unknown)}: the scene has no such "
                             f"camera; choose from {', '.join(ALL_CAMERAS)}")
        recorded = [c for c in extra if c in self.cameras]
        if recorded:
            raise ValueError(f"--extra-cameras {','.join(recorded)}: {self.cfg.input} "
                             "recorded it already; name only cameras it lacks")
        if not self.physics_only:
            raise ValueError(f"--extra-cameras views cameras nobody recorded from the physics: "
                             f"it needs --backend sim with silhouette edges (or no edge "
                             f"channel), not {self.cfg.backend} with {self.edges} edges")
        return extra

    def _edge_method(self) -> str:
        """``cfg.edges``, with ``auto`` resolved: silhouette where the backend can tell the
        foreground (sim; color given enough episodes to estimate the empty workspace), canny
        elsewhere."""
        if self.cfg.edges != AUTO_EDGES:
            return check_edge_method(self.cfg.edges)
        if self.cfg.backend == "sim" or (self.cfg.backend == "color" and
                                         self.source.num_episodes >= MIN_EPISODES_FOR_EMPTY):
            return "silhouette"
        return "canny"

    def _empty_workspace(self, episodes: int = 40, per_episode: int = 5) -> dict[str, np.ndarray]:
        """Per camera, the median of frames spread over up to ``episodes`` episodes."""
        picked = np.unique(np.linspace(0, self.source.num_episodes - 1, episodes).round())
        frames: dict[str, list[np.ndarray]] = {cam: [] for cam in self.cameras}
        for ep in picked.astype(int):
            images = camera_frames(read_episode(self.source, int(ep)))
            for cam in self.cameras:
                steps = np.linspace(0, len(images[cam]) - 1, per_episode).round().astype(int)
                frames[cam].extend(images[cam][steps])
        return {cam: estimate_empty(f) for cam, f in frames.items()}

    def _dispatcher_for(self, episode: int) -> Dispatcher:
        if self._dispatcher is not None:
            return self._dispatcher
        objects = self.recorded["episodes"][episode]["objects"]
        layout = SceneLayout(objects=tuple((n, object_spec(i)) for n, i in objects.items()))
        if layout not in self._scenes:
            self._scenes[layout] = Scene(layout, self.size)
        return Dispatcher(make_segmenter("sim", scene=self._scenes[layout]),
                          self.cfg.representation, self.edges)

    def run(self, progress: bool = True) -> Path:
        cfg, source = self.cfg, self.source
        writer = BackgroundDatasetWriter(self.out, f"local/{self.out.name}",
                                         int(source.meta.fps), self.features, use_videos=False)
        edges = f" ({self.edges} edges)" if REPRESENTATIONS[cfg.representation][1] else ""
        bar = tqdm(total=source.meta.total_frames, unit="frame", disable=not progress,
                   desc=f"render {cfg.backend} {cfg.representation}{edges}")
        episodes = self.recorded.get("episodes", [])
        try:
            for ep in range(source.num_episodes):
                data = read_episode(source, ep)
                dispatcher = self._dispatcher_for(ep)
                call = dispatcher.set_task(
                    self.override or parse_task(str(source.meta.episodes[ep]["tasks"][0])))
                images = camera_frames(data)
                physics = data.get(PHYSICS) if cfg.backend == "sim" else None
                views: dict[str, list] = {cam: [] for cam in (*self.cameras, *self.extra)}
                for t in range(len(data["timestamp"])):
                    frame = {c: images[c][t] for c in self.cameras} | dict.fromkeys(self.extra,
                                                                                     self.unread)
                    frame_views = dispatcher.views(frame, None if physics is None else physics[t])
                    for cam, view in frame_views.items():
                        views[cam].append(view)
                frames = {k: data[k] for k in self.carried}
                frames |= {IMAGE_PREFIX + c: np.asarray(v) for c, v in views.items()}
                meta = episodes[ep] if ep < len(episodes) else {"episode_index": ep}
                writer.add_episode(frames, call.text, dict(meta, task=call.text))
                bar.update(len(data["timestamp"]))
            return writer.finish({
                "derived_from": str(Path(cfg.input).resolve()), "backend": cfg.backend,
                "representation": cfg.representation, "edges": self.edges,
                "task_override": cfg.task or None, "image_size": self.size,
                "source": {k: v for k, v in self.recorded.items() if k != "episodes"},
            })
        finally:
            bar.close()
            writer.close()
            for scene in self._scenes.values():
                scene.close()


@writes_output("render", lambda cfg, *_, **__: cfg.out)
def render_dataset(cfg: RenderConfig, progress: bool = True) -> Path:
    """Re-render ``cfg.input`` through the dispatcher into a new dataset at ``cfg.out``."""
    return DatasetRenderer(cfg).run(progress)
