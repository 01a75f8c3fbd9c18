import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from lerobot.datasets.compute_stats import (
    DEFAULT_QUANTILES,
    auto_downsample_height_width,
    get_feature_stats,
    sample_indices,
)
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from de_distill.datasets.episode_writer import PENDING_VIDEOS, EpisodeArrayWriter, image_stats
from de_distill.datasets.recording import DatasetWriter

ENCODER = DatasetWriter.video_encoder("h264")
TASK = "stack red on blue"


def _features(dtype: str) -> dict:
    image = {"dtype": dtype, "shape": (32, 32, 3), "names": ["height", "width", "channels"]}
    return {"observation.images.a": dict(image), "observation.images.b": dict(image),
            "observation.state": {"dtype": "float32", "shape": (4,), "names": None},
            "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
            "next.done": {"dtype": "bool", "shape": (1,), "names": None}}


def _episodes(count: int = 3) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    episodes = []
    for e in range(count):
        length = 12 + 5 * e
        # Smooth moving blobs rather than noise: what cameras see, and what video compresses.
        yy, xx = np.mgrid[:32, :32]
        frames = np.stack([np.stack([(np.sin((xx + t + c * 7) / 5) * 120 + 128)
                                     for c in range(3)], -1) for t in range(length)])
        episodes.append({
            "observation.images.a": frames.astype(np.uint8),
            "observation.images.b": (255 - frames).astype(np.uint8),
            "observation.state": rng.normal(size=(length, 4)).astype(np.float32),
            "next.reward": rng.random((length, 1)).astype(np.float32),
            "next.done": (np.arange(length) == length - 1)[:, None],
        })
    return episodes


def _lerobot_reference(root: Path, dtype: str, episodes: list[dict]) -> Path:
    """The same episodes written frame by frame with LeRobot's own API."""
    ds = LeRobotDataset.create("local/ref", fps=20, features=_features(dtype), root=root,
                               use_videos=dtype == "video", rgb_encoder=ENCODER)
    for episode in episodes:
        for t in range(len(episode["next.done"])):
            ds.add_frame({k: v[t] for k, v in episode.items()} | {"task": TASK})
        ds.save_episode(parallel_encoding=False)
    ds.finalize()
    return root


def _ours(out: Path, dtype: str, episodes: list[dict]) -> Path:
    writer = DatasetWriter(out, "local/ref", 20, _features(dtype), use_videos=dtype == "video")
    for episode in episodes:
        writer.add_episode(episode, TASK, {})
    return writer.finish({})


@pytest.mark.parametrize("dtype", ["video", "image"])
def test_whole_episode_writer_matches_lerobots_per_frame_writer(tmp_path, dtype):
    episodes = _episodes()
    ours = LeRobotDataset("local/ref", root=_ours(tmp_path / "ours", dtype, episodes),
                          video_backend="pyav")
    ref = LeRobotDataset("local/ref", root=_lerobot_reference(tmp_path / "ref", dtype, episodes),
                         video_backend="pyav")
    assert len(ours) == len(ref) == sum(len(e["next.done"]) for e in episodes)
    for i in range(len(ref)):
        a, b = ours[i], ref[i]
        assert a.keys() == b.keys()
        for key in b:
            if hasattr(b[key], "shape"):
                assert (a[key] == b[key]).all(), (i, key)
            else:
                assert a[key] == b[key], (i, key)
    info = [json.loads((d.root / "meta/info.json").read_text()) for d in (ours, ref)]
    assert info[0] == info[1]
    stats = [json.loads((d.root / "meta/stats.json").read_text()) for d in (ours, ref)]
    assert stats[0].keys() == stats[1].keys()
    for key in stats[1]:
        for name, value in stats[1][key].items():
            # LeRobot sums image moments in float32 (relative error ~1e-5 already at these
            # sizes); ours are exact (test_image_stats_are_lerobots_exactly_computed)
            moment = key.startswith("observation.images") and name in ("mean", "std")
            np.testing.assert_allclose(stats[0][key][name], value, atol=1e-6,
                                       rtol=1e-4 if moment else 1e-7, err_msg=f"{key} {name}")
    tables = [pq.read_table(next((d.root / "meta/episodes").rglob("*.parquet")))
              for d in (ours, ref)]
    assert tables[0].column_names == tables[1].column_names
    # Image features store exactly the frames given (lossless PNG bytes).
    if dtype == "image":
        start = int(ours.meta.episodes[1]["dataset_from_index"])
        got = (ours[start + 3]["observation.images.b"].numpy() * 255).round().astype(np.uint8)
        assert (got.transpose(1, 2, 0) == episodes[1]["observation.images.b"][3]).all()


@pytest.mark.parametrize("shape", [(150, 64, 64, 3), (700, 48, 40, 1), (120, 200, 180, 3)])
def test_image_stats_are_lerobots_exactly_computed(shape):
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, shape, dtype=np.uint8)
    frames[:, : shape[1] // 4] = 7  # a lopsided distribution, so quantiles are not uniform
    ours = image_stats(frames)
    sample = np.stack([auto_downsample_height_width(f.transpose(2, 0, 1))
                       for f in frames[sample_indices(len(frames))]])
    lerobot = get_feature_stats(sample, axis=(0, 2, 3), keepdims=True,
                                quantile_list=DEFAULT_QUANTILES)
    assert ours.keys() == lerobot.keys()
    assert ours["count"] == lerobot["count"] == len(sample)
    for name in ("min", "max", "q01", "q10", "q50", "q90", "q99"):  # the same histogram
        np.testing.assert_array_equal(ours[name], lerobot[name][0] / 255.0, err_msg=name)
    pixels = sample.transpose(1, 0, 2, 3).reshape(shape[-1], -1).astype(np.float64)
    np.testing.assert_allclose(ours["mean"].ravel(), pixels.mean(1) / 255, rtol=1e-6)
    np.testing.assert_allclose(ours["std"].ravel(), pixels.std(1) / 255, rtol=1e-5)
    for name in ("mean", "std"):  # LeRobot sums in float32: ~1% off at 2.4M pixels a channel
        np.testing.assert_allclose(ours[name], lerobot[name][0] / 255.0, rtol=2e-2)


def test_files_roll_over_when_full(tmp_path):
    episodes = _episodes(4)
    for episode in episodes:  # incompressible frames: an episode's PNG bytes are 40-80 kB
        episode["observation.images.a"] = np.random.default_rng(1).integers(
            0, 256, episode["observation.images.a"].shape, dtype=np.uint8)
    meta = LeRobotDatasetMetadata.create("local/roll", fps=20, features=_features("image"),
                                         root=tmp_path / "roll", use_videos=False,
                                         data_files_size_in_mb=0.2)
    writer = EpisodeArrayWriter(meta=meta, root=meta.root, rgb_encoder=ENCODER,
                                depth_encoder=None, encoder_threads=None, batch_encoding_size=1)
    for episode in episodes:
        writer.save_arrays(episode, TASK)
    writer.finalize()
    assert len(list((meta.root / "data").rglob("*.parquet"))) >= 2
    ds = LeRobotDataset("local/roll", root=meta.root)
    assert len(ds) == sum(len(e["next.done"]) for e in episodes)
    last = episodes[-1]
    start = int(ds.meta.episodes[3]["dataset_from_index"])
    for t in (0, len(last["next.done"]) - 1):
        got = (ds[start + t]["observation.images.a"].numpy() * 255).round().astype(np.uint8)
        assert (got.transpose(1, 2, 0) == last["observation.images.a"][t]).all()
        np.testing.assert_array_equal(ds[start + t]["observation.state"].numpy(),
                                      last["observation.state"][t])


def _video_dataset(root: Path, episodes: list[dict], **sizes) -> LeRobotDataset:
    meta = LeRobotDatasetMetadata.create("local/v", fps=20, features=_features("video"),
                                         root=root, use_videos=True, **sizes)
    writer = EpisodeArrayWriter(meta=meta, root=meta.root, rgb_encoder=ENCODER,
                                depth_encoder=None, encoder_threads=None, batch_encoding_size=1)
    for episode in episodes:
        writer.save_arrays(episode, TASK)
    writer.finalize()
    return LeRobotDataset("local/v", root=root, video_backend="pyav")


def test_videos_join_once_per_file_and_roll_over(tmp_path):
    """Episode videos wait and are joined per file: the frames are the same whether the
    episodes share one file or roll over into several."""
    episodes = _episodes(5)
    one = _video_dataset(tmp_path / "one", episodes)
    many = _video_dataset(tmp_path / "many", episodes, video_files_size_in_mb=0.004)
    files = sorted((many.root / "videos/observation.images.a").rglob("*.mp4"))
    assert len(list((one.root / "videos/observation.images.a").rglob("*.mp4"))) == 1
    assert 2 <= len(files) <= 5
    assert not (many.root / PENDING_VIDEOS).exists() and not (one.root / PENDING_VIDEOS).exists()
    assert len(one) == len(many) == sum(len(e["next.done"]) for e in episodes)
    for i in range(len(one)):
        for key in ("observation.images.a", "observation.images.b"):
            assert (one[i][key] == many[i][key]).all(), (i, key)
    first_in_file = [e for e in many.meta.episodes
                     if e["videos/observation.images.a/from_timestamp"] == 0]
    assert len(first_in_file) == len(files)


def test_wrong_arrays_name_the_feature(tmp_path):
    writer = DatasetWriter(tmp_path / "bad", "local/bad", 20, _features("video"), use_videos=True)
    episode = _episodes(1)[0]
    with pytest.raises(ValueError, match="observation.state.*shape"):
        writer.add_episode(episode | {"observation.state": episode["observation.state"][:, :3]},
                           TASK, {})
    with pytest.raises(ValueError, match="lacks feature 'next.reward'"):
        writer.add_episode({k: v for k, v in episode.items() if k != "next.reward"}, TASK, {})
    with pytest.raises(ValueError, match="uint8"):
        floats = episode["observation.images.a"] / 255
        writer.add_episode(episode | {"observation.images.a": floats}, TASK, {})
