"""Where the test suite's CPU goes: the tests run one after another (no pytest-xdist), and for
each its wall time and the machine's busy core-seconds while it ran, read from /proc/stat, so
the processes a test starts (CLI and LeRobot commands, fork servers, Ray, torchrun) count as
well, which a per-process CPU clock such as ``/usr/bin/time`` leaves out once they run in
sessions of their own. Run it on an otherwise idle machine.

    python bench/suite_cpu.py [--top 25] [-- PYTEST_ARGS...]   # default: the whole tests/

Prints one JSON object (the machine, totals, the costliest tests and files) and a summary.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PLUGIN = '''
import json, os, time
OUT = open(os.environ["SUITE_CPU_LOG"], "a", buffering=1)
FIELDS = (1, 2, 3, 6, 7, 8)  # user nice system irq softirq steal
TICK = os.sysconf("SC_CLK_TCK")
def busy():
    with open("/proc/stat") as f:
        values = f.readline().split()
    return sum(int(values[i]) for i in FIELDS) / TICK
START = {}
def pytest_runtest_logstart(nodeid, location):
    START[nodeid] = (time.time(), busy())
def pytest_runtest_logfinish(nodeid, location):
    wall, cpu = START.pop(nodeid)
    OUT.write(json.dumps({"test": nodeid, "wall_s": round(time.time() - wall, 2),
                          "busy_core_s": round(busy() - cpu, 2)}) + "\\n")
'''


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=25, help="tests and files to list")
    parser.add_argument("pytest_args", nargs="*", default=["tests"],
                        help="what pytest runs (after --)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "suite_cpu_plugin.py").write_text(PLUGIN)
        log = Path(tmp) / "tests.jsonl"
        env = os.environ | {"SUITE_CPU_LOG": str(log),
                            "PYTHONPATH": os.pathsep.join(filter(None, [
                                tmp, os.environ.get("PYTHONPATH", "")]))}
        env.setdefault("MUJOCO_GL", "egl")
        start = time.time()
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist",
                               "-p", "suite_cpu_plugin", *args.pytest_args],
                              cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
        wall = time.time() - start
        rows = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    if not rows:
        sys.exit(f"suite_cpu: pytest ran no test (exit {done.returncode}): "
                 f"{done.stdout.strip().splitlines()[-1:]}")
    per_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for row in rows:
        entry = per_file[row["test"].split("::")[0]]
        entry[0] += row["wall_s"]
        entry[1] += row["busy_core_s"]
        entry[2] += 1
    files = sorted(({"file": f, "tests": n, "wall_s": round(w, 1), "busy_core_s": round(c, 1)}
                    for f, (w, c, n) in per_file.items()), key=lambda r: -r["busy_core_s"])
    tests = sorted(rows, key=lambda r: -r["busy_core_s"])
    busy = sum(r["busy_core_s"] for r in rows)
    result = {"cpu": cpu_model(), "cores": os.cpu_count(), "pytest_exit": done.returncode,
              "tests": len(rows), "wall_s": round(wall, 1),
              "tests_wall_s": round(sum(r["wall_s"] for r in rows), 1),
              "tests_busy_core_s": round(busy, 1),
              "top_tests": tests[:args.top], "top_files": files[:args.top]}
    print(json.dumps(result, indent=1))
    costliest = ", ".join(f"{r['test'].split('::')[-1]} {r['busy_core_s']:.0f}"
                          for r in tests[:3])
    print(f"suite_cpu: {len(rows)} tests on {result['cpu']}, {wall:.0f} s wall one after "
          f"another, {busy:.0f} busy core-s in the tests; costliest: {costliest}")


if __name__ == "__main__":
    main()
