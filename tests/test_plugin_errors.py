import os
import subprocess
import sys
from pathlib import Path

import pytest

from de_distill.plugin_errors import input_error
from de_distill.sim import StackTask

BIN = Path(sys.executable).parent


def test_our_input_errors_are_found_through_the_exceptions_that_wrap_them():
    try:
        try:
            StackTask.parse("red-on-red")
        except ValueError as ours:
            raise RuntimeError("wrapped by the caller") from ours
    except RuntimeError as wrapper:
        found = input_error(wrapper)
    assert isinstance(found, ValueError) and "itself" in str(found)
    try:
        int("not a number")  # a ValueError, but not one of ours
    except ValueError as foreign:
        assert input_error(foreign) is None
    assert input_error(None) is None


def _run(command: str, *flags: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / command), *flags], capture_output=True, text=True, cwd=cwd,
                          env=os.environ | {"HF_HUB_OFFLINE": "1"})


@pytest.mark.slow
def test_bad_input_inside_lerobots_commands_is_one_line(source, tmp_path):
    """A raw-RGB dataset for the executor (lerobot-train) and an unknown colour in --env.task
    (lerobot-eval, while draccus parses): one line naming the problem, no traceback."""
    train = _run("lerobot-train", "--policy.type=de_executor", "--dataset.repo_id=local/rgb",
                 f"--dataset.root={source}", "--policy.push_to_hub=false", "--steps=1",
                 f"--output_dir={tmp_path / 'train'}", "--wandb.enable=false", cwd=tmp_path)
    evaluate = _run("lerobot-eval", "--env.type=rgb_stacking", "--env.task=purple-on-red",
                    "--policy.path=unused", f"--output_dir={tmp_path / 'eval'}", cwd=tmp_path)
    for done, command, message in (
            (train, "lerobot-train", "--policy.type=de_executor needs dispatcher views"),
            (evaluate, "lerobot-eval", "unknown colour 'purple'")):
        assert done.returncode != 0
        assert "Traceback" not in done.stderr
        last = done.stderr.strip().splitlines()[-1]
        assert last.startswith(f"{command}: error: ") and message in last, done.stderr[-1500:]
