"""The fork server every local child comes from (``de_distill/parallel.py``): started early on
request, and gone with the process that started it."""

import subprocess
import sys
import time
from pathlib import Path

from tests.processes import live_processes, stat_fields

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
    for child, fields in live_processes().items():
        if int(fields[1]) != pid:
            continue
        try:
            if b"forkserver" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
        except OSError:  # gone since
            continue
    return found


def test_start_fork_server_starts_it_before_any_child_and_it_dies_with_its_client():
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, "3"], stdout=subprocess.PIPE,
                            text=True)
    client = int(proc.stdout.readline())
    servers = _forkservers_of(client)
    assert len(servers) == 1  # running while its client has started no child
    proc.kill()
    proc.wait()
    deadline = time.time() + 30  # the server notices while it may still be importing
    while stat_fields(servers[0]) is not None and time.time() < deadline:
        time.sleep(0.1)
    assert stat_fields(servers[0]) is None
