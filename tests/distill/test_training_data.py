import json
import shutil

import numpy as np
import pytest
import torch

from de_distill.cli import main
from de_distill.datasets.features import METADATA_FILE, STATE
from de_distill.datasets.reading import open_dataset
from de_distill.distill.bc import TrainConfig, train
from de_distill.distill.frame_cache import FrameCache
from de_distill.distill.policy_teacher import StudentTeacher, load_policy
from de_distill.distill.training_data import (
    BatchSampler,
    open_training_data,
    start_frame_weights,
)
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.env import STATE_NAMES
from tests.before_load import before_wrist_load


@pytest.fixture(scope="module")
def halves(views, tmp_path_factory):
    """``views`` cut in two datasets: its first two episodes, and its last."""
    from lerobot.datasets.dataset_tools import delete_episodes

    root = tmp_path_factory.mktemp("halves")
    parts = []
    for name, dropped in (("first", [2]), ("last", [0, 1])):
        delete_episodes(open_dataset(views), dropped, output_dir=root / name,
                        repo_id=f"local/{name}")
        shutil.copy(views / METADATA_FILE, root / name / METADATA_FILE)
        parts.append(root / name)
    return parts


@pytest.mark.parametrize("kind", ["memory", "disk"])
def test_several_datasets_cache_the_frames_of_their_merge(views, halves, tmp_path, kind):
    data = open_training_data(halves, "executor")
    whole = open_dataset(views)
    one = FrameCache.build(whole, data.cameras)
    both = FrameCache.build_many(data.datasets, data.cameras, kind, tmp_path / "cache")
    assert both.kind == kind and len(both) == len(one) == whole.meta.total_frames
    every = torch.arange(len(one))
    assert torch.equal(both.images(every), one.images(every))
    assert torch.equal(both.state, one.state) and torch.equal(both.action, one.action)
    # the state's normalisation is that of the whole (LeRobot's aggregate, to rounding)
    for stat in ("mean", "std"):
        np.testing.assert_allclose(data.stats[STATE][stat], whole.meta.stats[STATE][stat],
                                   rtol=1e-5, atol=1e-7)
    both.remove()
    assert not (tmp_path / "cache").exists()


def test_training_on_several_datasets_is_training_on_their_merge(views, halves, tmp_path):
    start = tmp_path / "start"  # normalisation from a checkpoint: the runs can agree bit for bit
    common = dict(steps=6, batch_size=16, eval_every=0, final_eval=False, lr=3e-3, seed=3)
    train(TrainConfig(dataset=str(views), out=str(start), **common), progress=False)
    merged, split = tmp_path / "merged", tmp_path / "split"
    train(TrainConfig(dataset=str(views), out=str(merged), init_from=str(start / "last"),
                      **common), progress=False)
    train(TrainConfig(dataset=str(halves[0]), more_datasets=(str(halves[1]),), out=str(split),
                      init_from=str(start / "last"), **common), progress=False)
    a, b = load_policy(merged / "last").state_dict(), load_policy(split / "last").state_dict()
    for name, value in a.items():
        assert torch.equal(b[name], value), name
    moved = [name for name, value in load_policy(start / "last").state_dict().items()
             if not torch.equal(a[name], value)]
    assert moved  # both runs trained, and trained alike


def test_weights_give_each_dataset_its_share_of_the_batches():
    gen = torch.Generator().manual_seed(0)
    lengths = [100, 900]
    idx = BatchSampler(lengths, (3.0, 1.0))(1000, 40_000, gen)
    assert idx.min() >= 0 and idx.max() < 1000
    share = float((idx < 100).float().mean())
    assert abs(share - 0.75) < 0.01  # 3 : 1, though the first holds a tenth of the frames
    assert len(torch.unique(idx[idx < 100])) == 100  # every frame of the small one is drawn
    assert len(torch.unique(idx[idx >= 100])) > 850
    # no weights: uniform over the cache (DAgger's frames too), as torch.randint
    uniform = BatchSampler(lengths)(1200, 64, torch.Generator().manual_seed(4))
    assert torch.equal(uniform, torch.randint(0, 1200, (64,),
                                              generator=torch.Generator().manual_seed(4)))


def test_start_weight_draws_each_episodes_first_frames_more_often():
    weights = start_frame_weights([10, 30], 5, 4.0)
    assert weights.tolist() == [4.0] * 5 + [1.0] * 5 + [4.0] * 5 + [1.0] * 25
    gen = torch.Generator().manual_seed(0)
    # pooled (no dataset weights): each frame in proportion to its weight, 70 + 35 in all
    idx = BatchSampler([40, 20], (), [weights, start_frame_weights([20], 5, 4.0)])(
        60, 100_000, gen)
    starts = torch.isin(idx, torch.tensor([*range(5), *range(10, 15), *range(40, 45)]))
    assert abs(float(starts.float().mean()) - 60 / 105) < 0.01
    assert abs(float((idx < 40).float().mean()) - 70 / 105) < 0.01
    # with dataset weights the shares stay theirs and the emphasis acts within each
    idx = BatchSampler([40, 20], (1.0, 3.0), [weights, torch.ones(20).double()])(
        60, 100_000, gen)
    assert abs(float((idx < 40).float().mean()) - 0.25) < 0.01
    assert abs(float((idx < 5).float().mean()) - 0.25 * 20 / 70) < 0.01
    with pytest.raises(ValueError, match="the weight must be positive"):
        start_frame_weights([10], 5, 0.0)


def test_train_on_weighted_datasets_from_the_command_line(halves, tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", "--dataset", str(halves[0]), str(halves[1]), "--steps", "3",
            "--batch-size", "8", "--eval-every", "0", "--no-final-eval", "--out", str(run)]
    assert main([*args, "--dataset-weights", "1", "3"]) == 0
    saved = json.loads((run / "train_config.json").read_text())
    assert saved["dataset"] == str(halves[0]) and saved["more_datasets"] == [str(halves[1])]
    assert saved["dataset_weights"] == [1.0, 3.0]
    assert (run / "last").is_dir() and not (run / "frame_cache").exists()
    capsys.readouterr()
    bad = tmp_path / "bad"
    for extra, message in (
            (["--dataset-weights", "1"], "gives 1 weights for 2 datasets; give one per"),
            (["--dataset-weights", "1", "0"], "'0' is not a positive number"),
            (["--dataset-weights", "1", "2", "--dagger-rounds", "1"],
             "--dataset-weights with --dagger-rounds"),
            (["--start-weight", "0"], "'0' is not a positive number"),
            (["--start-weight", "2", "--dagger-rounds", "1"],
             "--start-weight with --dagger-rounds")):
        out = [str(bad) if a == str(run) else a for a in args]
        try:
            code = main([*out, *extra])
        except SystemExit as exc:  # a malformed flag value: argparse's exit
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert message in err[-1], err
        assert not bad.exists()


def test_datasets_a_student_cannot_train_on_together_are_refused(source, halves, tmp_path,
                                                                 capsys):
    out = tmp_path / "mixed"
    assert main(["train", "--dataset", str(halves[0]), str(source), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs dispatcher views" in err and str(source) in err
    assert not out.exists()


def test_start_weight_reaches_the_batches(halves, tmp_path):
    """The same run with its episodes' first frames weighted learns differently, and says so
    in its train_config.json."""
    runs = {}
    for weight in (1.0, 8.0):
        cfg = TrainConfig(dataset=str(halves[0]), more_datasets=(str(halves[1]),),
                          out=str(tmp_path / f"w{weight}"), steps=3, batch_size=8,
                          eval_every=0, final_eval=False, start_weight=weight, start_frames=3)
        runs[weight] = train(cfg, progress=False)
    saved = json.loads((runs[8.0] / "train_config.json").read_text())
    assert saved["start_weight"] == 8.0 and saved["start_frames"] == 3
    plain, weighted = (load_policy(runs[w] / "last").state_dict() for w in (1.0, 8.0))
    assert any(not torch.equal(plain[k], weighted[k]) for k in plain)


@pytest.fixture(scope="module")
def before_load(views, tmp_path_factory):
    """``views`` as a dataset recorded before the wrist load joined the state."""
    return before_wrist_load(views, tmp_path_factory.mktemp("before_load"))


def test_a_dataset_from_before_the_wrist_load_trains_a_student_of_its_eight(
        views, before_load, tmp_path, capsys):
    """It trains an executor of 8 state components that acts on today's 11; a checkpoint of
    8 fine-tunes on 11-component data, not the other way round; the two do not mix."""
    old = open_dataset(before_load).meta.features[STATE]
    assert tuple(old["shape"]) == (8,) and old["names"] == list(STATE_NAMES[:8])
    common = dict(steps=3, batch_size=8, eval_every=0, final_eval=False)
    eight = train(TrainConfig(dataset=str(before_load), out=str(tmp_path / "eight"), **common),
                  progress=False)
    policy = load_policy(eight / "last")
    assert policy.config.state_dim == 8 and policy.state_mean.shape == (8,)
    env = RGBStackingEnv(object_set="cubes")
    student = StudentTeacher(policy, "sim")
    student.bind(env)
    obs, _ = env.reset(seed=0)
    student.reset(StackTask("red", "blue"))
    assert obs["state"].shape == (len(STATE_NAMES),) and student.act(obs).shape == (5,)
    env.close()
    train(TrainConfig(dataset=str(views), out=str(tmp_path / "on"), init_from=str(eight / "last"),
                      **common), progress=False)
    assert load_policy(tmp_path / "on" / "last").config.state_dim == 8
    eleven = train(TrainConfig(dataset=str(views), out=str(tmp_path / "eleven"), **common),
                   progress=False)
    for args, message in (
            (["--dataset", str(before_load), "--init-from", str(eleven / "last")],
             "reads a 11-component state, the dataset holds 8"),
            (["--dataset", str(views), str(before_load)],
             "observation.state has 11 and 8 components")):
        out = tmp_path / "refused"
        assert main(["train", *args, "--out", str(out), "--steps", "1"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
        assert not out.exists()


def test_frames_added_to_a_cache_keep_its_state_components(before_load):
    """DAgger's rounds on a dataset from before the wrist load: today's states are cut."""
    cache = FrameCache.build(open_dataset(before_load), ("front_left", "front_right",
                                                        "back_left"))
    n = len(cache)
    state = np.arange(2 * len(STATE_NAMES), dtype=np.float32).reshape(2, -1)
    cache.add(np.zeros((2, 3, 64, 64, 3), np.uint8), state, np.zeros((2, 5), np.float32))
    assert cache.state.shape == (n + 2, 8)
    torch.testing.assert_close(cache.state[n:], torch.from_numpy(state[:, :8]))
