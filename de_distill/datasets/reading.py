"""Reading whole episodes of a LeRobot v3 dataset as numpy arrays, fast and exactly.

Columns come straight from the parquet files (float64 stays float64, which exact
re-rendering from physics states needs); videos are decoded sequentially once per episode;
images come back as uint8 (H, W, 3).
"""

from __future__ import annotations

import errno
import functools
import io
import json
import logging
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from PIL import Image

from de_distill.datasets.features import IMAGE_PREFIX
from de_distill.datasets.recording import is_dataset

DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT})
"""Write errors that mean: no room for the output (full disk, quota, file-size limit)."""


class DatasetCorruptError(ValueError):
    """A dataset file is truncated or damaged."""


def _damaged(root: Path, path: Path, exc: BaseException) -> DatasetCorruptError:
    reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return DatasetCorruptError(f"dataset {root} is damaged: {path.relative_to(root)}: {reason}; "
                               "restore it from a copy or collect it again")


def check_dataset_files(root: Path) -> None:
    """Cheap integrity checks: JSON metadata parses, parquet footers and video headers read."""
    import av

    for path in sorted((root / "meta").glob("*.json")):
        try:
            json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise _damaged(root, path, exc) from None
    for path in sorted(root.rglob("*.parquet")):
        try:
            pq.read_metadata(path)
        except (pa.ArrowException, OSError) as exc:
            raise _damaged(root, path, exc) from None
    for path in sorted((root / "videos").rglob("*.mp4")):
        try:
            with av.open(str(path)) as container:
                if not container.streams.video or container.streams.video[0].frames == 0:
                    raise ValueError("no video frames")
        except (av.FFmpegError, ValueError, OSError) as exc:
            raise _damaged(root, path, exc) from None


def open_dataset(path: str | Path):
    """Load a local LeRobot dataset, or fail with one line naming the problem."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(path)
    if not root.is_dir():
        raise FileNotFoundError(f"dataset directory {root} does not exist")
    if not is_dataset(root):
        raise ValueError(f"{root} is not a LeRobot dataset (no meta/info.json); "
                         "give the directory that `de-distill collect` or LeRobot wrote")
    check_dataset_files(root)
    hf_log = logging.getLogger("datasets")
    level, hf_log.level = hf_log.level, logging.CRITICAL  # its error lines would duplicate ours
    try:
        return LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")
    except Exception as exc:  # a corrupt or partial dataset: name it, no traceback
        disk_full = disk_error(exc)
        if disk_full is not None:
            raise disk_full from None
        cause = exc
        while cause.__context__ is not None and not isinstance(cause, pa.ArrowException):
            cause = cause.__context__
        raise ValueError(f"cannot load the dataset in {root}: {type(cause).__name__}: "
                         f"{str(cause).splitlines()[0] if str(cause) else ''}; restore it "
                         "from a copy or collect it again") from None
    finally:
        hf_log.setLevel(level)


def disk_error(exc: BaseException) -> OSError | None:
    """The disk-full or file-too-large error behind ``exc``, if any."""
    while exc is not None:
        if isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
            return exc
        exc = exc.__context__
    return None


@functools.lru_cache(maxsize=2)
def _table(path: Path) -> pa.Table:
    return pq.read_table(path)


def _column(array: pa.ChunkedArray) -> np.ndarray:
    array = array.combine_chunks()
    if pa.types.is_fixed_size_list(array.type) or pa.types.is_list(array.type):
        flat = array.flatten().to_numpy(zero_copy_only=False)
        return flat.reshape(len(array), -1)
    return array.to_numpy(zero_copy_only=False)


def _decode_image(cell: dict) -> np.ndarray:
    image = Image.open(io.BytesIO(cell["bytes"])) if cell.get("bytes") else Image.open(cell["path"])
    return np.asarray(image.convert("RGB"))


def read_episode(dataset, episode: int) -> dict[str, np.ndarray]:
    """Every feature of one episode: arrays of length T (images uint8 (T, H, W, 3))."""
    from de_distill.datasets.lerobot_internals import decode_video_frames

    meta = dataset.meta
    ep = meta.episodes[episode]
    table = _table(Path(dataset.root) / meta.get_data_file_path(episode))
    rows = table.filter(pc.equal(table["episode_index"], episode))
    out: dict[str, np.ndarray] = {}
    for name, feature in meta.features.items():
        if feature["dtype"] == "video":
            continue
        if feature["dtype"] == "image":
            out[name] = np.stack([_decode_image(c) for c in rows[name].to_pylist()])
        else:
            out[name] = _column(rows[name]).reshape(len(rows), *feature["shape"])
    timestamps = out["timestamp"].reshape(-1)
    for name in meta.video_keys:
        start = float(ep[f"videos/{name}/from_timestamp"])
        frames = decode_video_frames(Path(dataset.root) / meta.get_video_file_path(episode, name),
                                     [start + float(t) for t in timestamps],
                                     dataset.tolerance_s, "pyav", return_uint8=True)
        out[name] = frames.permute(0, 2, 3, 1).numpy()
    return out


def camera_frames(episode: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The episode's camera arrays keyed by camera name."""
    return {k[len(IMAGE_PREFIX):]: v for k, v in episode.items() if k.startswith(IMAGE_PREFIX)}
