"""Writing LeRobot datasets atomically: build in ``DIR.partial``, rename when complete."""

from __future__ import annotations

import json
import os
import queue
import shutil
from pathlib import Path

import numpy as np

from de_distill.datasets.features import METADATA_FILE
from de_distill.parallel import child_context, die_with_parent

VIDEO_CODECS = ("h264", "libsvtav1")
"""Video encoders offered for camera features (h264 is the fast one on CPUs)."""


def partial_path(out: Path) -> Path:
    return out.with_name(out.name + ".partial")


def is_dataset(path: Path) -> bool:
    """A finished LeRobot v3 dataset directory (``meta/info.json`` present)."""
    return (Path(path) / "meta" / "info.json").is_file()


class DatasetWriter:
    """Appends whole episodes to a new LeRobot dataset under ``out.partial``."""

    def __init__(self, out: Path, repo_id: str, fps: int, features: dict, *,
                 use_videos: bool, vcodec: str = "h264") -> None:
        import av

        from de_distill.datasets.episode_writer import EpisodeArrayWriter
        from de_distill.datasets.lerobot_internals import LeRobotDatasetMetadata

        # Silence libx264's per-file statistics.
        av.logging.set_libav_level(av.logging.ERROR)

        encoder = self.video_encoder(vcodec)
        self.out = Path(out)
        self.root = partial_path(self.out)
        shutil.rmtree(self.root, ignore_errors=True)
        self.root.parent.mkdir(parents=True, exist_ok=True)
        meta = LeRobotDatasetMetadata.create(repo_id, fps=fps, features=features, root=self.root,
                                             use_videos=use_videos)
        # Whole episodes from arrays (LeRobot's per-frame path round-trips every frame as PNG).
        self.writer = EpisodeArrayWriter(meta=meta, root=self.root, rgb_encoder=encoder,
                                         depth_encoder=None, encoder_threads=None,
                                         batch_encoding_size=1)
        self.episodes: list[dict] = []
        """Our metadata of each episode written."""
        self.lengths: list[int] = []
        """Frames of each episode written."""

    @staticmethod
    def video_encoder(vcodec: str):
        """LeRobot encoder settings of our camera videos."""
        from de_distill.datasets.lerobot_internals import RGBEncoderConfig

        if vcodec not in VIDEO_CODECS:
            raise ValueError(
                f"unknown video codec {vcodec!r}; choose from {', '.join(VIDEO_CODECS)}")
        # 4:4:4 keeps full colour resolution (colour segmentation of 64 px views needs it).
        return (RGBEncoderConfig(vcodec="h264", pix_fmt="yuv444p", preset="ultrafast", crf=18)
                if vcodec == "h264" else RGBEncoderConfig())

    def add_episode(self, frames: dict[str, np.ndarray], task: str, meta: dict) -> None:
        self.writer.save_arrays(frames, task)
        self.episodes.append(meta)
        self.lengths.append(len(next(iter(frames.values()))))

    def finish(self, info: dict) -> Path:
        """Finalize, write our sidecar metadata, check that the dataset reads back as written
        (:func:`verify_dataset`), and only then move it into place."""
        from de_distill.datasets.verify import DatasetCheckError, verify_dataset

        self.writer.finalize()
        sidecar = self.root / METADATA_FILE
        sidecar.write_text(json.dumps(info | {"episodes": self.episodes}, indent=1))
        try:
            verify_dataset(self.root, self.lengths)
        except DatasetCheckError as exc:
            raise DatasetCheckError(
                f"{self.out} was not written: the finished dataset failed its check ({exc}); "
                "run the same command again (collect continues from its staged episodes with "
                "--resume)") from None
        if self.out.exists():
            shutil.rmtree(self.out)
        self.root.replace(self.out)
        return self.out


def read_metadata(root: Path) -> dict:
    """Our sidecar metadata of a dataset this project wrote ({} for a foreign dataset)."""
    path = Path(root) / METADATA_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def _writer_process(parent: int, args: tuple, inbox, outbox) -> None:
    die_with_parent(parent)
    try:
        writer = DatasetWriter(*args[:4], **args[4])
        while True:
            message = inbox.get()
            if message[0] == "episode":
                writer.add_episode(*message[1:])
            else:
                outbox.put(("done", str(writer.finish(message[1]))))
                return
    except BaseException as exc:  # reported to the parent, which raises it
        outbox.put(("error", f"{type(exc).__name__}: {exc}", getattr(exc, "errno", None)))


class BackgroundDatasetWriter:
    """A :class:`DatasetWriter` in its own process: encoding overlaps the caller's work."""

    def __init__(self, out: Path, repo_id: str, fps: int, features: dict, **kwargs) -> None:
        ctx = child_context()
        self._inbox, self._outbox = ctx.Queue(maxsize=2), ctx.Queue()
        self._process = ctx.Process(target=_writer_process,
                                    args=(os.getpid(), (out, repo_id, fps, features, kwargs),
                                          self._inbox, self._outbox), daemon=True)
        self._process.start()

    @staticmethod
    def _failure(text: str, code: int | None) -> Exception:
        message = f"dataset writer failed: {text}"
        return OSError(code, message) if code else RuntimeError(message)

    def _check(self) -> None:
        if not self._outbox.empty():
            raise self._failure(*self._outbox.get()[1:])
        if not self._process.is_alive():
            raise RuntimeError("dataset writer process died")

    def _put(self, message: tuple) -> None:
        """Hand a message to the writer; never block on a writer that has stopped."""
        while True:
            self._check()
            try:
                self._inbox.put(message, timeout=1.0)
                return
            except queue.Full:
                continue

    def add_episode(self, frames: dict[str, np.ndarray], task: str, meta: dict) -> None:
        self._put(("episode", frames, task, meta))

    def finish(self, info: dict) -> Path:
        self._put(("finish", info))
        while True:
            try:
                kind, text, *code = self._outbox.get(timeout=1.0)
                break
            except queue.Empty:
                if not self._process.is_alive() and self._outbox.empty():
                    raise RuntimeError("dataset writer process died") from None
        self._process.join()
        if kind == "error":
            raise self._failure(text, *code)
        return Path(text)

    def close(self) -> None:
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        # Episodes still buffered for a writer that is gone must not hold up our exit
        # (a Queue's feeder thread otherwise waits forever to flush them).
        self._inbox.cancel_join_thread()
        self._inbox.close()
