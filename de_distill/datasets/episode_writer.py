"""Saving whole episodes from arrays into a LeRobot v3 dataset.

LeRobot's writer takes one frame at a time: it writes every camera frame to a PNG file,
reads the files back to encode the videos and to compute statistics, and maps every parquet
row through ``embed_images`` even when no column holds an image (together ~3/4 of its CPU
time on 64x64 cameras), and appends every episode's video to its camera's file by
re-muxing the whole file (quadratic in the episodes). Collection and rendering hold whole
episodes in memory, so :class:`EpisodeArrayWriter` encodes videos and PNG bytes straight
from the arrays, computes LeRobot's statistics on the same sampled frames, and joins each
video file once, when it is full or the dataset is finalized. Episode metadata, info and
stats go through LeRobot's own code, so ``LeRobotDataset`` reads the result like any dataset
it wrote itself.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import av
import cv2
import datasets
import numpy as np
import pyarrow.parquet as pq

from de_distill.datasets.features import LEROBOT_COLUMNS
from de_distill.datasets.lerobot_internals import (
    LeRobotDatasetWriter,
    VideoEncoderConfig,
    auto_downsample_height_width,
    compute_episode_stats,
    concatenate_video_files,
    get_file_size_in_mb,
    get_hf_features_from_features,
    get_video_duration_in_s,
    sample_indices,
    uint8_statistics,
    update_chunk_file_indices,
    write_info,
)

VISUAL = ("image", "video")
PENDING_VIDEOS = "pending_videos"
"""Directory in the dataset under construction where episode videos wait to be joined."""
PNG_LEVEL = 1
"""zlib level of image features' PNG bytes (LeRobot's 6 is ~3x slower; masks stay small)."""


def encode_video(frames: np.ndarray, path: Path, fps: int, encoder: VideoEncoderConfig,
                 threads: int | None = None) -> None:
    """Encode ``(T, H, W, 3)`` uint8 RGB frames into an MP4 with LeRobot's codec options."""
    with av.open(str(path), "w") as container:
        stream = container.add_stream(encoder.vcodec, fps,
                                      options=encoder.get_codec_options(threads, as_strings=True))
        stream.pix_fmt = encoder.pix_fmt
        stream.height, stream.width = frames.shape[1:3]
        stream.time_base = Fraction(1, fps)
        for i, frame in enumerate(frames):
            picture = av.VideoFrame.from_ndarray(frame, format="rgb24")
            picture.pts = i
            container.mux(stream.encode(picture))
        container.mux(stream.encode())


def png_bytes(image: np.ndarray) -> bytes:
    """Lossless PNG of an ``(H, W, C)`` uint8 image (C = 1 or 3, RGB order)."""
    pixels = image[..., ::-1] if image.shape[-1] == 3 else image[..., 0]
    ok, data = cv2.imencode(".png", np.ascontiguousarray(pixels),
                            [cv2.IMWRITE_PNG_COMPRESSION, PNG_LEVEL])
    if not ok:
        raise ValueError(f"could not PNG-encode an image of shape {image.shape}")
    return data.tobytes()


def image_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's per-channel image statistics in [0, 1], from the frames it would sample.

    The same numbers as ``get_feature_stats`` on those frames (mean and std to float32
    rounding), ~30x faster: uint8 pixels take 256 values, so one ``bincount`` per channel
    gives min, max and moments exactly and, binned on LeRobot's own edges, the very histogram
    its ``RunningQuantileStats`` interpolates its quantiles from.
    """
    sample = np.stack([auto_downsample_height_width(f.transpose(2, 0, 1))
                       for f in frames[sample_indices(len(frames))]])
    channels = sample.shape[1]
    counts = np.stack([np.bincount(sample[:, c].ravel(), minlength=256) for c in range(channels)])
    stats = uint8_statistics(counts)
    stats["count"] = np.array([len(sample)])
    return {k: v if k == "count" else v.reshape(channels, 1, 1) / 255.0
            for k, v in stats.items()}


@dataclass
class VideoFile:
    """A camera's video file being filled, and the episode videos waiting to join it."""

    chunk: int = 0
    file: int = 0
    size_mb: float = 0.0
    """Size of its episodes so far, joined or waiting."""
    duration_s: float = 0.0
    """Their duration: where the next episode starts."""
    pending: list[Path] = field(default_factory=list)


class EpisodeArrayWriter(LeRobotDatasetWriter):
    """LeRobot's dataset writer with one more entry point: a whole episode as arrays."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._data_file = (0, 0)
        """(chunk, file) index of the data file being written."""
        self._data_file_mb = 0.0
        """Its size so far (arrow bytes)."""
        self._videos: dict[str, VideoFile] = {}
        """The video file being filled, per camera."""

    def _add_video(self, key: str, index: int, frames: np.ndarray) -> dict:
        """Encode one episode's camera video; it waits beside the dataset until its file is
        joined. LeRobot appends every episode to the file at once, re-muxing all of it, which
        costs time quadratic in the episodes (~2 s per episode at 400 on 64 px cameras)."""
        meta = self._meta
        pending = self._root / PENDING_VIDEOS / key
        pending.mkdir(parents=True, exist_ok=True)
        path = pending / f"episode_{index:06d}.mp4"
        encode_video(frames, path, meta.fps, self._rgb_encoder, self._encoder_threads)
        size_mb, duration_s = get_file_size_in_mb(path), get_video_duration_in_s(path)
        video = self._videos.setdefault(key, VideoFile())
        if video.size_mb > 0 and video.size_mb + size_mb >= meta.video_files_size_in_mb:
            self._join_videos(key)
            video.chunk, video.file = update_chunk_file_indices(video.chunk, video.file,
                                                                meta.chunks_size)
            video.size_mb = video.duration_s = 0.0
        start_s = video.duration_s
        video.pending.append(path)
        video.size_mb += size_mb
        video.duration_s += duration_s
        if index == 0:  # LeRobot reads the video info off the first episode's file
            self._join_videos(key)
            meta.update_video_info(key, video_encoder=self._rgb_encoder)
            write_info(meta.info, meta.root)
        return {f"videos/{key}/chunk_index": video.chunk, f"videos/{key}/file_index": video.file,
                f"videos/{key}/from_timestamp": start_s,
                f"videos/{key}/to_timestamp": start_s + duration_s}

    def _join_videos(self, key: str) -> None:
        """Append the camera's waiting episode videos to its file (stream copy, one pass)."""
        video = self._videos[key]
        if not video.pending:
            return
        target = self._root / self._meta.video_path.format(
            video_key=key, chunk_index=video.chunk, file_index=video.file)
        target.parent.mkdir(parents=True, exist_ok=True)
        inputs = [target, *video.pending] if target.exists() else video.pending
        missing = [p for p in inputs if not p.is_file()]
        if missing:
            raise RuntimeError(f"cannot join the videos of {key}: {missing[0]} is gone")
        if len(inputs) == 1:
            shutil.move(inputs[0], target)
        else:
            try:
                concatenate_video_files(inputs, target)
            except av.FFmpegError as exc:  # PyAV names its temporary list, not the culprit
                raise RuntimeError(f"joining the videos of {key} into {target.name} failed: "
                                   f"{exc}") from None
        for path in video.pending:
            path.unlink(missing_ok=True)
        video.pending = []

    def finalize(self) -> None:
        for key in self._videos:
            self._join_videos(key)
        shutil.rmtree(self._root / PENDING_VIDEOS, ignore_errors=True)
        super().finalize()

    def _check_frames(self, frames: dict[str, np.ndarray], length: int) -> None:
        for key, ft in self._meta.features.items():
            if key in LEROBOT_COLUMNS:
                continue
            if key not in frames:
                raise ValueError(f"episode lacks feature {key!r}")
            shape = tuple(ft["shape"])
            got = frames[key].shape
            if len(frames[key]) != length or (got[1:] != shape and got[1:] + (1,) != shape):
                raise ValueError(f"feature {key!r}: expected {length} frames of shape {shape}, "
                                 f"got an array of shape {got}")
            if ft["dtype"] in VISUAL and frames[key].dtype != np.uint8:
                raise ValueError(f"feature {key!r}: expected uint8 images, got {frames[key].dtype}")

    def save_arrays(self, frames: dict[str, np.ndarray], task: str) -> None:
        """Append one episode: ``frames[key]`` holds every frame of feature ``key``."""
        meta = self._meta
        length = len(next(iter(frames.values())))
        self._check_frames(frames, length)
        index = meta.total_episodes
        meta.save_episode_tasks([task])
        start = meta.total_frames
        buffer: dict[str, np.ndarray | list] = {
            "timestamp": (np.arange(length) / meta.fps).astype(np.float32),
            "frame_index": np.arange(length),
            "episode_index": np.full(length, index),
            "index": np.arange(start, start + length),
            "task_index": np.full(length, meta.get_task_index(task)),
        }
        stats = {}
        for key, ft in meta.features.items():
            if key in buffer:
                continue
            if ft["dtype"] in VISUAL:
                stats[key] = image_stats(frames[key])
                if ft["dtype"] == "image":
                    buffer[key] = [{"bytes": png_bytes(f), "path": None} for f in frames[key]]
            else:
                values = np.asarray(frames[key])
                buffer[key] = values.reshape(length) if tuple(ft["shape"]) == (1,) else values
        numeric = {k: v for k, v in buffer.items() if meta.features[k]["dtype"] not in VISUAL}
        stats |= compute_episode_stats(numeric, meta.features)
        stats = {k: stats[k] for k in meta.features if k in stats}  # LeRobot's column order
        episode = self._write_data(buffer, start, length)
        for key in meta.video_keys:
            episode |= self._add_video(key, index, frames[key])
        meta.save_episode(index, length, [task], stats, episode)
        self._recorded_frames += length
        self.episode_buffer = self._create_episode_buffer()

    def _write_data(self, buffer: dict, start: int, length: int) -> dict:
        """Append the episode's rows to the current data file, opening a new one when full."""
        features = get_hf_features_from_features(self._meta.features)
        table = datasets.Dataset.from_dict({k: buffer[k] for k in features},
                                           features=features).with_format("arrow")[:]
        size_mb = table.nbytes / 2**20
        if self._pq_writer is not None and (
                self._data_file_mb + size_mb >= self._meta.data_files_size_in_mb):
            self.close_writer()
            self._data_file = update_chunk_file_indices(*self._data_file, self._meta.chunks_size)
            self._data_file_mb = 0.0
        chunk, file = self._data_file
        if self._pq_writer is None:
            path = self._root / self._meta.data_path.format(chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._pq_writer = pq.ParquetWriter(path, schema=table.schema, compression="snappy",
                                               use_dictionary=True)
        self._pq_writer.write_table(table)
        self._data_file_mb += size_mb
        return {"data/chunk_index": chunk, "data/file_index": file,
                "dataset_from_index": start, "dataset_to_index": start + length}
