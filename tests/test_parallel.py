"""Ray and local worker pools give identical datasets and results; a killed worker loses
nothing (a local Ray cluster, ``ray.init(num_cpus=2)``, started by ``--ray local``)."""

from pathlib import Path

import numpy as np
import pytest
import ray

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.datasets.recording import read_metadata
from de_distill.eval.sweep import SweepConfig, run_sweep


@pytest.fixture(scope="module", autouse=True)
def ray_cluster(tmp_path_factory):
    marker = tmp_path_factory.mktemp("kill") / "killed"
    mp = pytest.MonkeyPatch()
    mp.setenv("DE_DISTILL_KILL_MARKER", str(marker))  # seen by the Ray workers started next
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)  # --ray local reuses it
    yield marker
    ray.shutdown()
    mp.undo()


def _episodes(root: Path) -> list[dict[str, np.ndarray]]:
    dataset = open_dataset(root)
    return [read_episode(dataset, i) for i in range(dataset.meta.total_episodes)]


def test_ray_collect_equals_local_and_survives_a_killed_worker(ray_cluster, tmp_path):
    common = dict(sets=("cubes", "set1"), episodes=4, use_videos=False, workers=2)
    local = collect(CollectConfig(out=str(tmp_path / "local"), **common), progress=False)
    on_ray = collect(CollectConfig(out=str(tmp_path / "ray"), ray="local",
                                   teacher="plugin:tests.teachers.plugin_teachers:make_kill_once",
                                   **common), progress=False)
    assert ray_cluster.exists(), "no worker was killed: the fault was not injected"
    meta_l, meta_r = read_metadata(local)["episodes"], read_metadata(on_ray)["episodes"]
    assert [e["seed"] for e in meta_r] == [e["seed"] for e in meta_l] == [0, 1, 2, 3]
    for a, b in zip(_episodes(local), _episodes(on_ray), strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_ray_eval_equals_local(tmp_path):
    cfg = dict(policies=("scripted",), sets=("cubes",), pairs=("red-on-blue", "green-on-red"),
               episodes=2)
    local = run_sweep(SweepConfig(**cfg), progress=False)
    on_ray = run_sweep(SweepConfig(ray="local", workers=2, **cfg), progress=False)
    assert [c.to_dict() for c in on_ray] == [c.to_dict() for c in local]


def test_bad_ray_address_fails_clearly(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["collect", "--out", "x", "--ray", "not an address"])
    assert exc.value.code == 2
    assert "is not a Ray address" in capsys.readouterr().err
