import json

import numpy as np
import pytest
import torch

import de_distill.distill.frame_cache as frame_cache
from de_distill.cli import main
from de_distill.datasets.features import camera_key
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.distill.bc import TrainConfig, train
from de_distill.distill.frame_cache import FrameCache, available_memory, choose_cache
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import STATE_NAMES


def _everything(cache: FrameCache) -> torch.Tensor:
    return cache.images(torch.arange(len(cache)))


def test_memory_and_disk_caches_hold_the_datasets_frames(views, tmp_path):
    dataset = open_dataset(views)
    memory = FrameCache.build(dataset, CAMERA_NAMES)
    disk = FrameCache.build(dataset, CAMERA_NAMES, "disk", tmp_path / "cache")
    assert memory.kind == "memory" and disk.kind == "disk"
    episodes = [read_episode(dataset, ep) for ep in range(dataset.num_episodes)]
    expected = np.concatenate([np.stack([e[camera_key(c)] for c in CAMERA_NAMES], axis=1)
                               for e in episodes]).transpose(0, 1, 4, 2, 3)
    assert len(memory) == len(disk) == len(expected) == dataset.meta.total_frames
    assert np.array_equal(_everything(memory).numpy(), expected)
    assert torch.equal(_everything(disk), _everything(memory))
    state = np.concatenate([e["observation.state"] for e in episodes])
    assert torch.equal(disk.state, memory.state) and np.allclose(memory.state.numpy(), state)
    assert torch.equal(disk.action, memory.action)
    # random indices, repeated and out of order, as a batch draws them
    idx = torch.randint(0, len(memory), (300,), generator=torch.Generator().manual_seed(1))
    assert np.array_equal(disk.images(idx).numpy(), expected[idx.numpy()])
    disk.close()


def test_added_frames_are_sampled_across_segments(views, tmp_path):
    dataset = open_dataset(views)
    caches = [FrameCache.build(dataset, CAMERA_NAMES),
              FrameCache.build(dataset, CAMERA_NAMES, "disk", tmp_path / "cache")]
    n = len(caches[0])
    rng = np.random.default_rng(0)
    extra = [rng.integers(0, 256, (k, 3, 64, 64, 3), dtype=np.uint8) for k in (5, 7)]
    for cache in caches:
        for images in extra:
            cache.add(images, np.ones((len(images), len(STATE_NAMES)), np.float32),
                      np.zeros((len(images), 5), np.float32))
    assert [len(c) for c in caches] == [n + 12] * 2
    idx = torch.tensor([n + 6, 0, n + 11, n + 4, n, 3, n + 5])
    for cache in caches:
        got = cache.images(idx).numpy()
        assert np.array_equal(got[0], extra[1][1].transpose(0, 3, 1, 2))
        assert np.array_equal(got[2], extra[1][6].transpose(0, 3, 1, 2))
        assert np.array_equal(got[3], extra[0][4].transpose(0, 3, 1, 2))
        assert np.array_equal(got[4], extra[0][0].transpose(0, 3, 1, 2))
        assert cache.state[n + 1].tolist() == [1.0] * len(STATE_NAMES)
    assert torch.equal(caches[0].images(idx), caches[1].images(idx))


class Crash(Exception):
    """The build dies half-way (a kill, a full disk, a decoding error)."""


def test_an_interrupted_disk_build_resumes_at_the_next_episode(views, tmp_path, monkeypatch):
    dataset = open_dataset(views)
    decoded, crashes = [], [2]  # the episode to die on, once

    def read_then_stop(ds, ep):
        if ep in crashes:
            crashes.remove(ep)
            decoded.append("stopped")
            raise Crash
        decoded.append(ep)
        return read_episode(ds, ep)

    monkeypatch.setattr(frame_cache, "read_episode", read_then_stop)
    directory = tmp_path / "cache"
    with pytest.raises(Crash):
        FrameCache.build(dataset, CAMERA_NAMES, "disk", directory)
    assert json.loads((directory / "index.json").read_text())["episodes_done"] == 2
    resumed = FrameCache.build(dataset, CAMERA_NAMES, "disk", directory)
    assert decoded == [0, 1, "stopped", 2]  # only the missing episode decoded again
    assert torch.equal(_everything(resumed), _everything(FrameCache.build(dataset, CAMERA_NAMES)))
    resumed.close()
    # a cache of other cameras is no cache of this one: rebuilt from the first episode
    decoded.clear()
    FrameCache.build(dataset, CAMERA_NAMES[:1], "disk", directory).close()
    assert decoded == [0, 1, 2]


def test_a_disk_without_room_is_refused_before_writing(views, tmp_path, monkeypatch, capsys):
    class Usage:
        free = 10_000_000

    monkeypatch.setattr(frame_cache.shutil, "disk_usage", lambda _: Usage)
    with pytest.raises(frame_cache.NoRoomError, match=r"needs 0\.\d GB more in .*0\.0 GB free"):
        FrameCache.build(open_dataset(views), CAMERA_NAMES, "disk", tmp_path / "cache")
    assert not list((tmp_path / "cache").glob("*.u8"))
    run = tmp_path / "run"
    assert main(["train", "--dataset", str(views), "--out", str(run), "--steps", "2",
                 "--cache", "disk", "--eval-every", "0", "--no-final-eval"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--cache memory" in err and "GB" in err


def test_auto_keeps_frames_in_memory_while_they_fit(tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       24000000 kB\nMemAvailable:   2000000 kB\n")
    assert available_memory(meminfo) == 2_048_000_000
    assert choose_cache("auto", 1000) == "memory"
    assert choose_cache("auto", 10 * available_memory()) == "disk"
    assert choose_cache("disk", 1) == "disk"
    with pytest.raises(ValueError, match="--cache 'ram'"):
        choose_cache("ram", 1)


def test_bc_gives_the_same_weights_with_either_cache(views, tmp_path):
    weights = {}
    for kind in ("memory", "disk"):
        run = train(TrainConfig(dataset=str(views), out=str(tmp_path / kind), steps=12,
                                batch_size=32, eval_every=0, final_eval=False, cache=kind,
                                channels=(4, 8, 8), seed=3), progress=False)
        weights[kind] = (run / "last" / "model.safetensors").read_bytes()
        assert (run / "best" / "model.safetensors").read_bytes() == weights[kind]
        assert not (run / "frame_cache").exists()  # removed once the run is done
        state = json.loads((run / "last" / "train_state.json").read_text())
        assert state["step"] == 12 and state["history"] == []  # no rollouts at the end
    assert weights["memory"] == weights["disk"]
