"""The benchmarks in ``bench/`` still run against the library as it is now: every script
imports and parses its flags, and the two in-process micro-benchmarks measure something."""

from __future__ import annotations

import json
import os
import runpy
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"
SCRIPTS = sorted(p for p in BENCH.glob("*.py") if p.stem != "students")


def _run(monkeypatch, script: Path, *args: str) -> None:
    """Run ``script`` in this process as ``python script args``; what it sets for itself
    (environment variables, OpenCV's threads) is undone after it."""
    monkeypatch.setattr(sys, "argv", [script.name, *args])
    monkeypatch.syspath_prepend(str(BENCH))  # the study benches import bench/students.py
    environment, threads = dict(os.environ), cv2.getNumThreads()
    try:
        runpy.run_path(str(script), run_name="__main__")
    finally:
        os.environ.clear()
        os.environ.update(environment)
        cv2.setNumThreads(threads)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_every_bench_imports_and_parses_its_flags(monkeypatch, capsys, script):
    with pytest.raises(SystemExit) as exit_:
        _run(monkeypatch, script, "--help")
    assert exit_.value.code == 0
    assert "usage:" in capsys.readouterr().out


def _result(capsys) -> dict:
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2, lines  # one JSON object and a one-line summary
    return json.loads(lines[0])


def test_train_speed_measures_every_variant(monkeypatch, capsys):
    _run(monkeypatch, BENCH / "train_speed.py", "--steps", "2", "--batch-size", "8",
         "--threads", "1")
    result = _result(capsys)
    rates = {k: v for k, v in result.items() if k.startswith("samples_per_s_")}
    assert set(rates) == {f"samples_per_s_{v}" for v in
                          ("fp32", "bf16", "fp32_no_augmentation", "fp32_nchw")}
    assert all(rate > 0 for rate in rates.values())
    assert result["batch_size"] == 8 and result["parameters"] > 10_000


def test_dispatcher_speed_measures_every_backend(monkeypatch, capsys):
    _run(monkeypatch, BENCH / "dispatcher_speed.py", "--frames", "5")
    rates = _result(capsys)["frames_per_s"]
    assert set(rates) == {"color/canny", "sim/canny", "color/silhouette", "sim/silhouette"}
    assert all(rate > 0 for rate in rates.values())


def test_single_stack_failures_counts_each_episode_once(monkeypatch, capsys):
    _run(monkeypatch, BENCH / "single_stack_failures.py", "--policy", "scripted",
         "--sets", "cubes", "--episodes", "2", "--steps", "20,300")
    (cell,) = _result(capsys)["cells"]
    within = cell["successes_within"]
    assert within["20"] == 0  # no stack is built in 20 steps
    assert within["300"] + sum(cell["failures"].values()) == 2
    assert within["300"] >= 1  # the expert stacks cubes (100 of 100 in bench/expert.py)


def test_release_poses_records_the_step_the_gripper_lets_go_over_the_bottom(monkeypatch):
    from de_distill.sim import RGBStackingEnv, StackTask
    from de_distill.teachers import make_teacher

    monkeypatch.syspath_prepend(str(BENCH))  # it imports bench/students.py
    bench = runpy.run_path(str(BENCH / "release_poses.py"))
    env = RGBStackingEnv(object_set="cubes", max_steps=300, render_images=False)
    expert = make_teacher("scripted")
    expert.bind(env)
    holding: list[bool] = []  # before each action: does the gripper hold the top?

    class Noting:
        def reset(self, task):
            holding.clear()
            expert.reset(task)

        def act(self, observation):
            holding.append(env.scene.grasped_object() == "red")
            return expert.act(observation)

    successes = 0
    for seed in (0, 1):
        result = bench["episode"](env, Noting(), StackTask("red", "blue"), seed)
        holding.append(env.scene.grasped_object() == "red")  # the state after the last step
        successes += result["success"]
        if result["success"]:  # let go right at the step recorded, the stack square
            release = result["release"]
            assert holding[release["step"] - 1] and not holding[release["step"]]
            assert release["offset_mm"] < 10 and release["tilt_deg"] < 10
            assert 0 <= result["lifted_tilt_deg"] < 10  # lifted square, 2 cm up
            assert 0 <= result["grasp_yaw_error_deg"] < 5  # closed on the grasp axis
    assert successes >= 1  # the expert stacks cubes


def test_velocity_fit_shows_a_policy_turning_at_half_the_experts_rate(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))
    from yaw_fit import velocity_fit

    recorded = np.zeros((4, 4))
    recorded[:, 3] = [1.0, -1.0, 0.2, 0.0]
    predicted = recorded.copy()
    predicted[:, 3] = [0.5, 0.5, 0.2, 0.0]  # half the rate, once the wrong way
    fit = velocity_fit(predicted, recorded, fast=0.5)
    assert fit["fast_turn_frames"] == 2
    assert fit["fast_turn_mean_abs_wz"] == 0.5 and fit["fast_turn_expert_mean_abs_wz"] == 1.0
    assert fit["fast_turn_same_sign"] == 0.5
    assert fit["squared_error"] == {"vx": 0.0, "vy": 0.0, "vz": 0.0, "wz": (0.25 + 2.25) / 4}


def test_yaw_fit_runs_checkpoints_on_every_recorded_frame(monkeypatch, capsys, views, tmp_path):
    from de_distill.datasets.reading import open_dataset
    from de_distill.distill import ExecutorConfig, ExecutorPolicy

    meta = open_dataset(views).meta
    for name, bins in (("regressed", 0), ("binned", 5)):
        ExecutorPolicy(ExecutorConfig(yaw_bins=bins)).save_pretrained(tmp_path / name)
    _run(monkeypatch, BENCH / "yaw_fit.py", "--dataset", str(views), "--episodes", "2",
         "--checkpoint", str(tmp_path / "regressed"), "--checkpoint", str(tmp_path / "binned"))
    result = _result(capsys)
    assert result["episodes"] == 2
    assert result["frames"] == sum(meta.episodes["length"][:2])
    assert set(result["policies"]) == {str(tmp_path / "regressed"), str(tmp_path / "binned")}
    for fit in result["policies"].values():
        assert all(0 <= e <= 4 for e in fit["squared_error"].values())
