"""Saving whole episodes from arrays into a LeRobot v3 dataset.

LeRobot's writer takes one frame at a time: it writes every camera frame to a PNG file,
reads the files back to encode the videos and to compute statistics, and maps every parquet
row through ``embed_images`` even when no column holds an image (together ~3/4 of its CPU
time on 64x64 cameras). Collection and rendering hold whole episodes in memory, so
:class:`EpisodeArrayWriter` encodes videos and PNG bytes straight from the arrays and
computes LeRobot's statistics (``get_feature_stats``) on the same sampled frames. Videos,
episode metadata, info and stats go through LeRobot's own code, so ``LeRobotDataset`` reads
the result like any dataset it wrote itself.
"""

from __future__ import annotations

import tempfile
from fractions import Fraction
from pathlib import Path

import av
import cv2
import datasets
import numpy as np
import pyarrow.parquet as pq
from lerobot.configs.video import VideoEncoderConfig
from lerobot.datasets.compute_stats import (
    DEFAULT_QUANTILES,
    auto_downsample_height_width,
    compute_episode_stats,
    get_feature_stats,
    sample_indices,
)
from lerobot.datasets.dataset_writer import DatasetWriter as LeRobotDatasetWriter
from lerobot.datasets.feature_utils import get_hf_features_from_features
from lerobot.datasets.utils import update_chunk_file_indices

from de_distill.datasets.features import LEROBOT_COLUMNS

VISUAL = ("image", "video")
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
    """LeRobot's per-channel image statistics in [0, 1], from the frames it would sample."""
    sample = [auto_downsample_height_width(f.transpose(2, 0, 1))
              for f in frames[sample_indices(len(frames))]]
    stats = get_feature_stats(np.stack(sample), axis=(0, 2, 3), keepdims=True,
                              quantile_list=DEFAULT_QUANTILES)
    return {k: v if k == "count" else np.squeeze(v / 255.0, axis=0) for k, v in stats.items()}


class EpisodeArrayWriter(LeRobotDatasetWriter):
    """LeRobot's dataset writer with one more entry point: a whole episode as arrays."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._data_file = (0, 0)
        """(chunk, file) index of the data file being written."""
        self._data_file_mb = 0.0
        """Its size so far (arrow bytes)."""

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
            path = Path(tempfile.mkdtemp(dir=self._root)) / f"{key}_{index:06d}.mp4"
            encode_video(frames[key], path, meta.fps, self._rgb_encoder, self._encoder_threads)
            # Moves or appends the file into the dataset's videos/ and removes its temp dir.
            episode |= self._save_episode_video(key, index, temp_path=path)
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
