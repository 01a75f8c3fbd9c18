"""One writer per output: concurrent runs refused, stale locks impossible, no orphans."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from de_distill.cli import main
from de_distill.datasets.recording import is_dataset
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.locking import OutputBusyError, lock_path, output_lock
from tests.cli_process import CliRun, run_cli
from tests.processes import live_processes
from tests.test_faults import _assert_same_episodes

HOLD = ("import sys; from de_distill.locking import output_lock\n"
        "with output_lock(sys.argv[1], 'collect'):\n"
        "    print('locked', flush=True); sys.stdin.read()")


class _Holder:
    """Another process holding the lock of ``out`` until closed (or killed)."""

    def __init__(self, out: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", HOLD, str(out)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "locked"

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=10)


@pytest.fixture
def held(tmp_path):
    out = tmp_path / "out"
    holder = _Holder(out)
    yield out, holder.proc.pid
    holder.close()


def _commands(out: Path, tmp: Path) -> dict[str, list[str]]:
    """Every writing command, aimed at ``out`` (inputs need not exist: the lock comes first)."""
    nothing = str(tmp / "nothing")
    return {
        "collect": ["collect", "--episodes", "1", "--out", str(out)],
        "render": ["render", "--input", nothing, "--out", str(out)],
        "train": ["train", "--dataset", nothing, "--out", str(out)],
        "finetune": ["finetune", "--policy", nothing, "--out", str(out)],
        "self-imitation": ["finetune", "--algo", "self-imitation", "--policy", nothing,
                           "--out", str(out)],
        "eval": ["eval", "--episodes", "1", "--out", str(out)],
        "import": ["import", nothing, "--out", str(out)],
        "export": ["export", nothing, "--out", str(out)],
        "demo": ["demo", "--out", str(out)],
    }


@pytest.mark.parametrize("command", list(_commands(Path("o"), Path("t"))))
def test_a_second_run_on_a_held_output_is_refused_naming_the_first(held, tmp_path, capsys,
                                                                    command):
    out, pid = held
    capsys.readouterr()
    assert main(_commands(out, tmp_path)[command]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{out} is being written by another run (pid {pid}" in err[0], err
    assert "de-distill collect" in err[0] and "started" in err[0]
    assert not out.exists()


def test_the_lock_is_free_after_a_run_and_after_a_killed_holder(tmp_path):
    out = tmp_path / "out"
    with output_lock(out, "collect"):
        assert lock_path(out).is_file()
        with pytest.raises(OutputBusyError), output_lock(out, "collect"):
            pass  # a second holder, even in the same process, is refused
    assert not lock_path(out).exists()
    holder = _Holder(out)
    os.kill(holder.proc.pid, signal.SIGKILL)
    holder.proc.wait()
    assert lock_path(out).exists()  # left behind, but nobody holds it
    with output_lock(out, "collect"):
        pass


@pytest.mark.slow
def test_two_concurrent_collections_one_refused_the_other_whole(source, tmp_path):
    """The same command twice on one output: the second stops at once, the first finishes
    and equals a lone run (``source`` collects the same episodes alone)."""
    out = tmp_path / "expert"
    args = ["collect", "--sets", "cubes,set1", "--episodes", "3", "--images", "--out", str(out)]
    first = CliRun(args, stderr_to=tmp_path / "first.err")
    deadline = time.time() + 300  # a safety net: the wait is for the lock, however slow
    while not lock_path(out).is_file() and first.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert lock_path(out).is_file(), "the first collection never took its lock"
    second = run_cli(args, stderr_to=tmp_path / "second.err")
    assert second.poll() == 2
    assert f"being written by another run (pid {first.pid}" in second.stderr()
    assert first.wait() == 0, first.stderr()[-2000:]
    _assert_same_episodes(out, source)


def _session_alive(sid: int) -> list[int]:
    return [pid for pid, fields in live_processes().items()
            if int(fields[3]) == sid]  # field 6 of stat: session id


@pytest.mark.slow
@pytest.mark.parametrize("command,processes", [("collect", 3), ("render", 3), ("finetune", 3)])
def test_no_process_of_a_sigkilled_run_outlives_it(source, tmp_path, command, processes):
    """SIGKILL of the main process alone: its children (collect's pool workers, render's
    dataset writer, fine-tuning's vector-env workers) die with it instead of writing on
    beside the next run."""
    out = tmp_path / "out"
    policy = tmp_path / "policy"
    ExecutorPolicy(ExecutorConfig(trained_task="stack red on blue")).save_pretrained(policy)
    args = {"collect": ["collect", "--episodes", "20", "--workers", "2", "--out", str(out)],
            "render": ["render", "--input", str(source), "--out", str(out)],
            "finetune": ["finetune", "--algo", "ppo", "--policy", str(policy), "--out", str(out),
                         "--num-envs", "2", "--steps", "100000"]}[command]
    run = CliRun(args)
    deadline = time.time() + 300  # a safety net: the wait is for the children, however slow
    while (time.time() < deadline and run.poll() is None
           and len(_session_alive(run.pid)) < processes):
        time.sleep(0.1)
    time.sleep(1.0)  # the children at work
    assert run.poll() is None and len(_session_alive(run.pid)) >= processes
    os.kill(run.pid, signal.SIGKILL)
    assert run.wait() == -signal.SIGKILL
    deadline = time.time() + 60
    while _session_alive(run.pid) and time.time() < deadline:
        time.sleep(0.1)
    assert _session_alive(run.pid) == []
    assert not is_dataset(out)
