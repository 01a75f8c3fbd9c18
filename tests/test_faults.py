"""Fault suite: kill -9 mid-run then resume, a full disk, damaged dataset files.

(The kill -9 of ``collect`` is in tests/datasets/test_collect.py and the killed Ray worker in
tests/test_parallel.py.)
"""

import hashlib
import json
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.datasets.recording import is_dataset, partial_path
from de_distill.distill.policy_teacher import load_policy
from tests.cli_process import CliRun, run_cli


def _episodes(root: Path) -> list[dict[str, np.ndarray]]:
    dataset = open_dataset(root)
    return [read_episode(dataset, i) for i in range(dataset.meta.total_episodes)]


def _assert_same_episodes(a: Path, b: Path) -> None:
    for x, y in zip(_episodes(a), _episodes(b), strict=True):
        assert x.keys() == y.keys()
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)


def _kill_when(args: list[str], ready, timeout: float = 300) -> None:
    """Run the CLI, SIGKILL its whole process group once ``ready()`` holds."""
    run = CliRun(args)
    deadline = time.time() + timeout
    while not ready() and run.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert run.poll() is None, "the run ended before the fault could be injected"
    os.killpg(run.pid, signal.SIGKILL)
    assert run.wait() == -signal.SIGKILL


def _digest(root: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(root)).encode() + path.read_bytes())
    return h.hexdigest()


@pytest.mark.slow
def test_killed_render_reruns_to_the_uninterrupted_result(source, views, tmp_path):
    out = tmp_path / "views"
    args = ["render", "--input", str(source), "--out", str(out)]
    _kill_when(args, lambda: (partial_path(out) / "meta").exists())
    assert not is_dataset(out)
    assert main(args) == 0
    _assert_same_episodes(out, views)


@pytest.mark.slow
def test_killed_training_resumes_from_its_last_checkpoint(views, tmp_path):
    run = tmp_path / "run"
    args = ["train", "--dataset", str(views), "--out", str(run), "--steps", "60",
            "--eval-every", "20", "--eval-episodes", "1", "--eval-max-steps", "30",
            "--eval-sets", "cubes",
            "--batch-size", "16"]
    _kill_when(args, lambda: (run / "last" / "train_state.json").exists())
    load_policy(run / "last")  # the checkpoint left behind is whole
    assert main(args) == 2  # a second run into the same directory needs --resume
    assert main([*args, "--resume"]) == 0
    history = json.loads((run / "last" / "train_state.json").read_text())["history"]
    assert [h["step"] for h in history] == [20, 40, 60]
    load_policy(run / "best")


def test_killed_eval_reuses_finished_cells(tmp_path):
    args = ["eval", "--policy", "scripted", "--sets", "cubes", "--pairs", "all",
            "--episodes", "3", "--videos", "0"]
    out = tmp_path / "killed"
    cells = out / "cells"
    _kill_when([*args, "--out", str(out)],
               lambda: cells.is_dir() and len(list(cells.glob("*.json"))) >= 2)
    finished = {p.name: p.read_text() for p in cells.glob("*.json")}
    assert 2 <= len(finished) < 6
    assert main([*args, "--out", str(out)]) == 0
    assert {p.name: p.read_text() for p in cells.glob("*.json")}.items() >= finished.items()
    assert main([*args, "--out", str(tmp_path / "fresh")]) == 0
    results = [json.loads((d / "results.json").read_text()) for d in (out, tmp_path / "fresh")]
    assert results[0] == results[1] and len(results[0]) == 6


@pytest.mark.slow
@pytest.mark.parametrize("command", ["render", "collect"])
def test_a_full_disk_fails_clearly_and_keeps_the_inputs(source, tmp_path, command):
    before = _digest(source)
    out = tmp_path / "out"
    args = (["render", "--input", str(source), "--out", str(out)] if command == "render" else
            ["collect", "--episodes", "3", "--out", str(out)])
    run = run_cli(args, stderr_to=tmp_path / "stderr", max_file_bytes=300_000)
    assert run.poll() == 1
    last = run.stderr().strip().splitlines()[-1]
    assert last.startswith(f"de-distill {command}: error: no room to write the output")
    assert "Traceback" not in run.stderr()
    assert not is_dataset(out) and _digest(source) == before


DAMAGE = {
    "truncated parquet": ("data/chunk-000/file-000.parquet", lambda b: b[: len(b) // 2]),
    "garbled parquet": ("data/chunk-000/file-000.parquet",
                        lambda b: b[:4096] + bytes(len(b) - 8192) + b[-4096:]),
    "broken info.json": ("meta/info.json", lambda b: b[:40]),
    "truncated episodes index": ("meta/episodes/chunk-000/file-000.parquet",
                                 lambda b: b[:100]),
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
@pytest.mark.parametrize("command", ["render", "train"])
def test_damaged_datasets_fail_in_one_line(source, views, tmp_path, capsys, damage, command):
    data = views if command == "train" else source
    broken = tmp_path / "broken"
    shutil.copytree(data, broken)
    name, spoil = DAMAGE[damage]
    (broken / name).write_bytes(spoil((broken / name).read_bytes()))
    args = (["render", "--input", str(broken), "--out", str(tmp_path / "out")]
            if command == "render" else
            ["train", "--dataset", str(broken), "--out", str(tmp_path / "out")])
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(broken) in err, err
    assert "damaged" in err or "cannot load" in err
    assert not (tmp_path / "out").exists()


def test_truncated_video_is_detected(tmp_path, capsys):
    videos = collect(CollectConfig(out=str(tmp_path / "video"), episodes=1), progress=False)
    mp4 = sorted((videos / "videos").rglob("*.mp4"))[0]
    mp4.write_bytes(mp4.read_bytes()[: mp4.stat().st_size // 3])
    capsys.readouterr()
    assert main(["render", "--input", str(videos), "--out", str(tmp_path / "out"),
                 "--backend", "color"]) == 2
    err = capsys.readouterr().err.strip()
    assert "is damaged" in err and mp4.name in err and len(err.splitlines()) == 1
