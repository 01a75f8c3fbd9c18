"""The one place that imports LeRobot's dataset internals: its episode writer, statistics
helpers, v3 file-layout utilities, video joining and decoding, and the dataset-card helper.

They are not LeRobot's public API and change between releases, so they are imported only
for the release they were written against; any other fails at once with one line naming it.
(Public API - ``LeRobotDataset``, ``PreTrainedConfig``, ``PreTrainedPolicy`` - is imported
where it is used.)
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import numpy as np

SUPPORTED_LEROBOT = "0.6.1"
"""The LeRobot release these internals are used from (pinned in pyproject.toml)."""


class LeRobotVersionError(RuntimeError):
    """The installed LeRobot is not the release de-distill's dataset code was written for."""


def check_lerobot_version(found: str | None = None) -> None:
    """Raise :class:`LeRobotVersionError` unless ``found`` (default: the installed LeRobot)
    is :data:`SUPPORTED_LEROBOT`."""
    if found is None:
        try:
            found = version("lerobot")
        except PackageNotFoundError:
            found = "none"
    if found != SUPPORTED_LEROBOT:
        raise LeRobotVersionError(
            f"de-distill's dataset code needs lerobot {SUPPORTED_LEROBOT} (found {found}); "
            f"install it with: pip install 'lerobot[dataset,training]=={SUPPORTED_LEROBOT}'")


check_lerobot_version()

from lerobot.configs.video import RGBEncoderConfig, VideoEncoderConfig  # noqa: E402
from lerobot.datasets.compute_stats import (  # noqa: E402
    DEFAULT_QUANTILES,
    RunningQuantileStats,
    auto_downsample_height_width,
    compute_episode_stats,
    sample_indices,
)
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata  # noqa: E402
from lerobot.datasets.dataset_writer import DatasetWriter as LeRobotDatasetWriter  # noqa: E402
from lerobot.datasets.feature_utils import get_hf_features_from_features  # noqa: E402
from lerobot.datasets.io_utils import get_file_size_in_mb, write_info  # noqa: E402
from lerobot.datasets.utils import (  # noqa: E402
    create_lerobot_dataset_card,
    update_chunk_file_indices,
)
from lerobot.datasets.video_utils import (  # noqa: E402
    concatenate_video_files,
    decode_video_frames,
    get_video_duration_in_s,
)


def uint8_statistics(counts: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's ``RunningQuantileStats`` statistics (min, max, mean, std, quantiles) of uint8
    values given as one 256-bin count per channel ((channels, 256)), without the values:
    LeRobot offers no constructor from a histogram, so its private state is set here, on its
    own bin edges (float32 bounds, so its +-1e-10 margin rounds as it does)."""
    values = np.arange(256, dtype=np.float32)
    present = counts > 0
    low = np.array([values[row].min() for row in present])
    high = np.array([values[row].max() for row in present])
    running = RunningQuantileStats(quantile_list=DEFAULT_QUANTILES)
    running._count = int(counts[0].sum())
    running._mean = (counts @ values.astype(np.float64) / running._count).astype(np.float32)
    running._mean_of_squares = (counts @ values.astype(np.float64) ** 2
                                / running._count).astype(np.float32)
    running._min, running._max = low, high
    running._bin_edges = [np.linspace(lo - 1e-10, hi + 1e-10, running._num_quantile_bins + 1)
                          for lo, hi in zip(low, high, strict=True)]
    running._histograms = [np.histogram(values, bins=edges, weights=row)[0]
                           for edges, row in zip(running._bin_edges, counts, strict=True)]
    return running.get_statistics()


__all__ = [
    "DEFAULT_QUANTILES", "SUPPORTED_LEROBOT", "LeRobotDatasetMetadata", "LeRobotDatasetWriter",
    "LeRobotVersionError", "RGBEncoderConfig", "RunningQuantileStats", "VideoEncoderConfig",
    "auto_downsample_height_width", "check_lerobot_version", "compute_episode_stats",
    "concatenate_video_files", "create_lerobot_dataset_card", "decode_video_frames",
    "get_file_size_in_mb", "get_hf_features_from_features", "get_video_duration_in_s",
    "sample_indices", "uint8_statistics", "update_chunk_file_indices", "write_info",
]
