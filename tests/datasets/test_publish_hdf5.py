import h5py
import numpy as np
import pytest

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.features import ACTION, PHYSICS, camera_key
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.datasets.recording import read_metadata
from de_distill.sim.arena import CAMERA_NAMES


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("pub") / "expert"
    return collect(CollectConfig(out=str(out), sets=("cubes",), episodes=2, use_videos=False),
                   progress=False)


def test_publish_dry_run_prints_the_card_and_writes_nothing(dataset, capsys):
    before = {p: p.stat().st_mtime_ns for p in dataset.rglob("*")}
    assert main(["publish", str(dataset), "--repo-id", "someone/rgb-stacking", "--dry-run"]) == 0
    assert {p: p.stat().st_mtime_ns for p in dataset.rglob("*")} == before
    assert not (dataset / "README.md").exists()
    out = capsys.readouterr().out
    episodes = read_metadata(dataset)["episodes"]
    rate = sum(e["success"] for e in episodes) / len(episodes)
    assert "**Teacher:** `scripted`" in out and f"success rate {rate:.1%}" in out
    assert 'LeRobotDataset("someone/rgb-stacking")' in out
    assert "pypi.org" not in out  # no page of ours there to link
    assert out.strip().splitlines()[-1] == (
        f"dry run: nothing written or uploaded; the card above would go to "
        f"{dataset / 'README.md'} and someone/rgb-stacking on the hub")


def test_publish_offline_fails_in_one_line_and_changes_nothing(dataset, capsys, monkeypatch,
                                                               tmp_path):
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))  # no stored token
    monkeypatch.delenv("HF_TOKEN", raising=False)
    before = sorted(p.name for p in dataset.iterdir())
    card = dataset / "README.md"
    card_before = card.read_text() if card.exists() else None
    assert main(["publish", str(dataset), "--repo-id", "someone/x"]) == 1
    assert "no Hugging Face token" in capsys.readouterr().err
    secret = "hf_" + "s3cr3t" * 6
    monkeypatch.setenv("HF_TOKEN", secret)
    assert main(["publish", str(dataset), "--repo-id", "someone/x"]) == 1
    err = capsys.readouterr().err
    assert "cannot reach the Hugging Face hub" in err and secret not in err
    assert len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in dataset.iterdir()) == before
    assert (card.read_text() if card.exists() else None) == card_before


def test_publish_bad_inputs(tmp_path, capsys, dataset):
    assert main(["publish", str(tmp_path), "--repo-id", "a/b", "--dry-run"]) == 2
    assert "not a LeRobot dataset" in capsys.readouterr().err
    assert main(["publish", str(dataset), "--repo-id", "no-slash", "--dry-run"]) == 2
    assert "USER/NAME" in capsys.readouterr().err


def test_hdf5_round_trip(dataset, tmp_path):
    h5 = tmp_path / "demo.hdf5"
    assert main(["export", str(dataset), "--format", "hdf5", "--out", str(h5)]) == 0
    with h5py.File(h5) as f:
        demo = f["data/demo_1"]
        assert set(demo) >= {"actions", "states", "rewards", "dones", "obs"}
        assert demo["obs/front_left_image"].dtype == np.uint8
        assert f["data"].attrs["total"] == sum(
            f[f"data/{d}"].attrs["num_samples"] for d in f["data"])
    back = tmp_path / "back"
    assert main(["import", str(h5), "--out", str(back)]) == 0
    a, b = open_dataset(dataset), open_dataset(back)
    assert b.num_episodes == a.num_episodes
    for ep in range(a.num_episodes):
        x, y = read_episode(a, ep), read_episode(b, ep)
        for key in (ACTION, PHYSICS, "observation.state", "next.reward", "next.done",
                    *(camera_key(c) for c in CAMERA_NAMES)):
            np.testing.assert_array_equal(x[key], y[key])
    assert read_metadata(back)["episodes"] == read_metadata(dataset)["episodes"]


def test_import_bad_files(tmp_path, capsys):
    assert main(["import", str(tmp_path / "none.hdf5"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err
    junk = tmp_path / "junk.hdf5"
    junk.write_bytes(b"not hdf5")
    assert main(["import", str(junk), "--out", str(tmp_path / "o")]) == 2
    assert "not a readable HDF5 file" in capsys.readouterr().err
