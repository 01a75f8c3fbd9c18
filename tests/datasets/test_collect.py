import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from de_distill.cli import main
from de_distill.datasets.collect import staging_path
from de_distill.datasets.features import ACTION, PHYSICS, camera_key
from de_distill.datasets.recording import is_dataset, read_metadata
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.starts import EpisodeStart, save_starts
from de_distill.sim.task import is_stacked
from de_distill.teachers import expert_action
from tests.cli_process import CliRun

PLUGINS = "plugin:tests.teachers.plugin_teachers"


def _load(root: Path) -> LeRobotDataset:
    return LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")


def test_collect_writes_a_lerobot_dataset(source):
    ds = _load(source)
    assert ds.num_episodes == 3 and len(ds) == ds.meta.info.total_frames > 100
    assert {camera_key(c) for c in CAMERA_NAMES} | {"observation.state", ACTION, PHYSICS,
                                                     "next.reward", "next.success",
                                                     "next.done"} <= set(ds.features)
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=16, shuffle=True)))
    assert batch[camera_key("front_left")].shape == (16, 3, 64, 64)
    assert batch[ACTION].shape == (16, 5) and batch["task"][0] == "stack red on blue"
    meta = read_metadata(source)
    assert [e["seed"] for e in meta["episodes"]] == [0, 1, 2]
    assert [e["object_set"] for e in meta["episodes"]] == ["cubes", "set1", "cubes"]
    assert meta["episodes"][1]["objects"] == {"red": "r3", "green": "s0", "blue": "b2"}
    lengths = [e["length"] for e in meta["episodes"]]
    assert sum(lengths) == ds.meta.info.total_frames and max(lengths) <= 400
    ends = np.cumsum(lengths) - 1
    assert [e["success"] for e in meta["episodes"]] == [bool(ds[int(i)]["next.success"])
                                                         for i in ends]
    assert not staging_path(source).exists()


def test_recorded_values_round_trip(source):
    ds = _load(source)
    meta = read_metadata(source)["episodes"][1]
    env = RGBStackingEnv(object_set=meta["object_set"])
    env.reset(seed=meta["seed"])
    start = int(ds.meta.episodes[1]["dataset_from_index"])
    task = StackTask.parse(meta["task"])
    for i in (start, start + 25, start + meta["length"] - 1):
        frame = ds[i]
        env.scene.set_state(frame[PHYSICS].numpy())
        images = env.scene.render()
        for cam in CAMERA_NAMES:
            stored = (frame[camera_key(cam)].permute(1, 2, 0).numpy() * 255).round()
            np.testing.assert_array_equal(stored.astype(np.uint8), images[cam])
        # The expert is a function of the state: its label is reproduced from the stored state.
        np.testing.assert_allclose(frame[ACTION].numpy(), expert_action(env.scene, task), atol=1e-5)
    last = ds[start + meta["length"] - 1]
    assert bool(last["next.done"]) and bool(last["next.success"]) == meta["success"]
    assert not any(bool(ds[i]["next.done"]) for i in range(start, start + meta["length"] - 1))


def test_action_noise_moves_the_episode_off_the_teachers_path_but_records_its_labels(
        source, tmp_path, capsys):
    """DART: the environment steps the noisy action, the dataset keeps the expert's own one,
    which is still the expert's function of the recorded state, and the noise replays."""
    out = tmp_path / "dart"
    flags = ["collect", "--sets", "cubes", "--seed", "0", "--episodes", "1", "--images",
             "--action-noise", "0.3"]
    assert main([*flags, "--out", str(out)]) == 0
    assert read_metadata(out)["action_noise"] == 0.3
    noisy, clean = _load(out), _load(source)
    env = RGBStackingEnv()
    env.reset(seed=0)
    task = StackTask.parse(read_metadata(out)["episodes"][0]["task"])
    for i in (0, 10, 30, 60):
        env.scene.set_state(noisy[i][PHYSICS].numpy())
        np.testing.assert_allclose(noisy[i][ACTION].numpy(), expert_action(env.scene, task),
                                   atol=1e-5)
    np.testing.assert_array_equal(noisy[0][ACTION].numpy(), clean[0][ACTION].numpy())
    assert not np.allclose(noisy[10][PHYSICS].numpy(), clean[10][PHYSICS].numpy(), atol=1e-3)
    again = tmp_path / "dart_again"
    assert main([*flags, "--out", str(again)]) == 0
    np.testing.assert_array_equal(_load(again).hf_dataset[PHYSICS], noisy.hf_dataset[PHYSICS])
    assert main([*flags, "--out", str(out), "--resume", "--action-noise", "0.1"]) == 2
    assert "action_noise 0.3 (now 0.1)" in capsys.readouterr().err
    assert main([*flags[:-1], "2", "--out", str(tmp_path / "bad")]) == 2
    assert "--action-noise must be between 0 and 1" in capsys.readouterr().err


def _staged(out: Path) -> int:
    return len(list(staging_path(out).glob("attempt_*.json")))


@pytest.mark.slow
def test_killed_collection_resumes_to_exactly_n_episodes(tmp_path, capsys):
    out = tmp_path / "killed"
    run = CliRun(["collect", "--episodes", "5", "--out", str(out), "--sets", "cubes,set2"])
    deadline = time.time() + 120
    while _staged(out) < 2 and time.time() < deadline:
        time.sleep(0.1)
    os.killpg(run.pid, signal.SIGKILL)
    assert run.wait() == -signal.SIGKILL
    staged = _staged(out)
    assert 2 <= staged < 5
    assert not is_dataset(out)  # nothing half-written where the dataset belongs
    assert main(["collect", "--episodes", "5", "--out", str(out), "--sets", "cubes,set2"]) == 2
    assert main(["collect", "--episodes", "5", "--out", str(out), "--sets", "cubes,set2",
                 "--resume"]) == 0
    ds = _load(out)
    assert ds.num_episodes == 5
    capsys.readouterr()
    assert main(["collect", "--episodes", "5", "--out", str(out), "--sets", "cubes,set2",
                 "--resume"]) == 0  # resumed once more: complete, nothing to do
    frames = sum(e["length"] for e in read_metadata(out)["episodes"])
    assert f"{out} is complete (5 episodes, {frames} frames)" in capsys.readouterr().out
    assert main(["collect", "--episodes", "6", "--out", str(out), "--sets", "cubes",
                 "--resume"]) == 2
    err = capsys.readouterr().err
    assert "finished with other settings: sets ['cubes', 'set2'] (now ['cubes'])" in err
    assert "episodes 5 (now 6)" in err and len(err.strip().splitlines()) == 1
    seeds = [e["seed"] for e in read_metadata(out)["episodes"]]
    assert seeds == [0, 1, 2, 3, 4]
    # Same as an uninterrupted run of the same seeds.
    fresh = tmp_path / "fresh"
    assert main(["collect", "--episodes", "5", "--out", str(fresh), "--sets", "cubes,set2"]) == 0
    a, b = _load(out), _load(fresh)
    np.testing.assert_array_equal(np.stack(a.hf_dataset[ACTION]), np.stack(b.hf_dataset[ACTION]))


def test_resume_with_other_settings_is_refused(tmp_path, capsys):
    out = tmp_path / "x"
    staging = staging_path(out)
    staging.mkdir(parents=True)
    (staging / "config.json").write_text(json.dumps({"teacher": "scripted", "sets": ["set3"]}))
    (staging / "attempt_000000.json").write_text("{}")
    assert main(["collect", "--episodes", "2", "--out", str(out), "--resume"]) == 2
    # only the set differs: a setting the staged run lacks came after it, its default
    assert "different settings than the staged run: sets;" in capsys.readouterr().err
    # but a run staged before the wrist load joined the state holds 8-component states
    (staging / "config.json").write_text(json.dumps({"teacher": "scripted"}))
    assert main(["collect", "--episodes", "2", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "staged with a 8-component state" in err[0], err
    (staging / "config.json").write_text(json.dumps({"teacher": "x", "state": ["tcp_x"]}))
    assert main(["collect", "--episodes", "2", "--out", str(out), "--resume"]) == 2
    assert "different settings than the staged run: teacher;" in capsys.readouterr().err


def test_successful_only_gives_up_clearly(tmp_path, capsys):
    out = tmp_path / "idle"
    code = main(["collect", "--teacher", f"{PLUGINS}:make_idle", "--episodes", "1",
                 "--out", str(out), "--successful-only", "--max-attempts", "2"])
    assert code == 1
    assert "only 0 of 1 episodes after 2 attempts" in capsys.readouterr().err
    assert not is_dataset(out)


def test_plugin_teacher_is_recorded(tmp_path):
    out = tmp_path / "plugin"
    assert main(["collect", "--teacher", f"{PLUGINS}:make_idle", "--episodes", "1",
                 "--out", str(out), "--images"]) == 0
    meta = read_metadata(out)
    assert meta["teacher"] == f"{PLUGINS}:make_idle"
    assert meta["episodes"][0]["teacher"] == "idle" and meta["episodes"][0]["length"] == 400


@pytest.mark.parametrize("teacher,message", [
    (f"{PLUGINS}:make_broken", "policy 'broken' raised at step 0: motor driver exploded"),
    (f"{PLUGINS}:make_not_a_teacher", "lacks reset, act"),
    ("plugin:no_such_module:make", "cannot import 'no_such_module'"),
    ("plugin:tests.teachers.plugin_teachers:nothing", "has no 'nothing'"),
    ("wizard", "unknown teacher 'wizard'"),
])
def test_bad_teachers_fail_in_one_line(tmp_path, capsys, teacher, message):
    out = tmp_path / "bad"
    assert main(["collect", "--teacher", teacher, "--episodes", "1", "--out", str(out)]) != 0
    err = capsys.readouterr().err.strip()
    assert message in err.splitlines()[-1] and "Traceback" not in err
    assert not is_dataset(out)



def test_episodes_start_at_a_programs_switch_point(tmp_path):
    """--stacked builds the stacks into every start: triple stack's second call, recorded."""
    out = tmp_path / "tower"
    assert main(["collect", "--stacked", "red-on-blue", "--task", "green-on-red",
                 "--episodes", "1", "--images", "--out", str(out)]) == 0
    meta = read_metadata(out)
    assert meta["stacked"] == ["red-on-blue"] and meta["condition"] == "none"
    first = _load(out)[0]
    assert first["task"] == "stack green on red"
    env = RGBStackingEnv(render_images=False)
    env.reset(seed=0)
    env.scene.set_state(first[PHYSICS].numpy().astype(np.float64))
    assert is_stacked(env.scene, StackTask("red", "blue"), ignore_robot=True)
    assert not is_stacked(env.scene, StackTask("green", "red"), ignore_robot=True)


    toppled = tmp_path / "toppled"
    assert main(["collect", "--stacked", "red-on-blue", "--task", "red-on-blue", "--toppled",
                 "--episodes", "1", "--images", "--out", str(toppled)]) == 0
    assert read_metadata(toppled)["toppled"] is True
    env.scene.set_state(_load(toppled)[0][PHYSICS].numpy().astype(np.float64))
    assert not is_stacked(env.scene, StackTask("red", "blue"), ignore_robot=True)


def test_bad_switch_points_fail_in_one_line(tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["collect", "--toppled", "--out", str(out)]) == 2
    assert "toppled acts on the last stacked object: give stacked too" in \
        capsys.readouterr().err
    assert main(["collect", "--stacked", "magenta-on-red", "--out", str(out)]) == 2
    assert "names magenta, which is not in this scene" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["collect", "--stacked", "red-on-red", "--out", str(out)])
    assert exc.value.code == 2 and "cannot stack red on itself" in capsys.readouterr().err
    assert not out.exists()


def _released_start(keep: tuple[str, ...]) -> EpisodeStart:
    env = RGBStackingEnv(render_images=False)
    env.reset(seed=3, options={"stacked": ["red-on-blue"], "released": True})
    return EpisodeStart(3, "cubes", "green-on-red", keep, env.scene.get_state())


def test_episodes_continue_from_recorded_starts(tmp_path, capsys):
    """--starts: each attempt begins at its recorded state, with its seed and task; with
    --successful-only it counts only if the start's earlier stacks still stand at the end."""
    start = _released_start(("red-on-blue",))
    starts = save_starts(tmp_path / "starts.npz", [start], "none")
    out = tmp_path / "continued"
    assert main(["collect", "--starts", str(starts), "--episodes", "1", "--images",
                 "--out", str(out)]) == 0
    meta = read_metadata(out)
    assert meta["starts"] == str(starts) and meta["episodes"][0]["seed"] == 3
    first = _load(out)[0]
    assert first["task"] == "stack green on red"
    np.testing.assert_allclose(first[PHYSICS].numpy(), start.physics)
    # blue-on-green never stands here (blue is under red): no attempt can count
    toppled = save_starts(tmp_path / "toppled.npz", [_released_start(("blue-on-green",))], "none")
    assert main(["collect", "--starts", str(toppled), "--episodes", "1", "--successful-only",
                 "--images", "--out", str(tmp_path / "none")]) == 1
    assert "only 0 of 1 episodes from the 1 starts" in capsys.readouterr().err
    assert main(["collect", "--starts", str(starts), "--stacked", "red-on-blue",
                 "--out", str(tmp_path / "both")]) == 2
    assert "without --stacked" in capsys.readouterr().err
    assert main(["collect", "--starts", str(tmp_path / "starts.npz.missing"),
                 "--out", str(tmp_path / "missing")]) == 2
    assert "is not a starts file" in capsys.readouterr().err
