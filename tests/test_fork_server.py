"""The fork server every local child comes from (``de_distill/parallel.py``): started early on
request, and gone with the process that started it."""

import subprocess
import sys
import time
from pathlib import Path

SCRIPT = """
import os, sys, time
from de_distill.parallel import start_fork_server
start_fork_server()
print(os.getpid(), flush=True)
time.sleep(float(sys.argv[1]))
"""


def _forkservers_of(pid: int) -> list[int]:
    """Live processes whose parent is ``pid`` and whose command line runs multiprocessing's
    fork server."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z" and b"forkserver" in cmdline:
            found.append(int(entry.name))
    return found


def _running(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}") / "stat").read_text().rsplit(") ", 1)[1][0] != "Z"
    except OSError:
        return False


def test_start_fork_server_starts_it_before_any_child_and_it_dies_with_its_client():
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, "3"], stdout=subprocess.PIPE,
                            text=True)
    client = int(proc.stdout.readline())
    servers = _forkservers_of(client)
    assert len(servers) == 1  # running while its client has started no child
    proc.kill()
    proc.wait()
    deadline = time.time() + 30  # the server notices while it may still be importing
    while _running(servers[0]) and time.time() < deadline:
        time.sleep(0.1)
    assert not _running(servers[0])
