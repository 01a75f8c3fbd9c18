"""The check a dataset passes before it is moved into place: it loads with LeRobot, its counts
are those written, and every episode's frames decode from every video at their timestamps.

A video join that silently drops an input (ffmpeg's concat demuxer logs a missing file and
goes on) or a truncated file is caught here, so a run that exits 0 has published a dataset
that reads back whole.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np


class DatasetCheckError(RuntimeError):
    """A dataset just written does not read back as it was written."""


def _frame_times(path: Path) -> np.ndarray:
    """Presentation times (s) of every frame of a video, decoding each one."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        return np.sort([float(frame.pts * stream.time_base)
                        for frame in container.decode(stream)])


def _check_videos(root: Path, meta, lengths: Sequence[int]) -> None:
    tolerance = 0.5 / meta.fps
    for key in meta.video_keys:
        files: dict[tuple[int, int], list[int]] = defaultdict(list)
        for i in range(len(lengths)):
            ep = meta.episodes[i]
            files[int(ep[f"videos/{key}/chunk_index"]), int(ep[f"videos/{key}/file_index"])] \
                .append(i)
        for (chunk, file), episodes in sorted(files.items()):
            path = root / meta.video_path.format(video_key=key, chunk_index=chunk,
                                                 file_index=file)
            try:
                times = _frame_times(path)
            except Exception as exc:  # missing or undecodable file: say which
                raise DatasetCheckError(f"{path.relative_to(root)} does not decode: {exc}") \
                    from None
            for i in episodes:
                start = float(meta.episodes[i][f"videos/{key}/from_timestamp"])
                gaps = _gaps(times, start + np.arange(lengths[i]) / meta.fps)
                missing = int((gaps > tolerance).sum())
                if missing:
                    raise DatasetCheckError(
                        f"{path.relative_to(root)} lacks {missing} of episode {i}'s "
                        f"{lengths[i]} frames of {key}")


def _gaps(times: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Distance (s) from each wanted timestamp to the nearest decoded frame."""
    if len(times) == 0:
        return np.full(len(wanted), np.inf)
    right = np.clip(np.searchsorted(times, wanted), 0, len(times) - 1)
    left = np.clip(right - 1, 0, len(times) - 1)
    return np.minimum(np.abs(times[right] - wanted), np.abs(times[left] - wanted))


def verify_dataset(root: Path, lengths: Sequence[int]) -> None:
    """Raise :class:`DatasetCheckError` unless the dataset at ``root`` holds exactly the
    episodes of ``lengths`` frames that were written, every video frame decodable."""
    from de_distill.datasets.reading import open_dataset

    try:
        dataset = open_dataset(root)
    except (ValueError, OSError) as exc:
        raise DatasetCheckError(str(exc).split("; restore")[0]) from None
    meta = dataset.meta
    recorded = [int(meta.episodes[i]["length"]) for i in range(meta.total_episodes)]
    if recorded != list(lengths) or meta.total_frames != sum(lengths):
        raise DatasetCheckError(
            f"it holds {meta.total_episodes} episodes, {meta.total_frames} frames; "
            f"{len(lengths)} episodes, {sum(lengths)} frames were written")
    _check_videos(Path(root), meta, lengths)
