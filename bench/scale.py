"""Collection throughput with 1 and 2 workers, local processes and Ray actors, side by side.

    python bench/scale.py [--episodes 40] [--baselines pinned,shared] [--images]

Each configuration collects the same scripted-expert episodes (seeds 0..N-1, cubes and set1)
into a fresh LeRobot dataset, in its own process; frames/s counts recorded frames over the
wall time of ``collect`` (a Ray cluster is started per configuration, its start-up reported
apart). Two baselines for scaling efficiency = frames/s with 2 workers / (2 x frames/s with 1):

- ``pinned``: every configuration gets as many cores as it has workers (``sched_setaffinity``
  before anything starts, inherited by its workers, the writer and Ray's processes), so one
  worker runs on one core - the textbook strong-scaling measurement;
- ``shared``: every configuration may use all of the machine's cores, so one worker already
  spreads its rendering threads and the writer over both.

Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_one(backend: str, workers: int, cores: int, episodes: int, images: bool) -> dict:
    """Collect once on ``cores`` cores; frames/s and the Ray start-up time."""
    os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:cores]))
    from de_distill.datasets.collect import CollectConfig, collect
    from de_distill.datasets.recording import read_metadata
    from de_distill.parallel import init_ray

    ray_start_s = 0.0
    if backend == "ray":  # started here, as collect would, to time it apart
        start = time.perf_counter()
        init_ray("local", workers)
        ray_start_s = time.perf_counter() - start
    work = Path(tempfile.mkdtemp(prefix="scale_"))
    try:
        start = time.perf_counter()
        out = collect(CollectConfig(out=str(work / "data"), sets=("cubes", "set1"),
                                    episodes=episodes, workers=workers, use_videos=not images,
                                    ray="local" if backend == "ray" else ""), progress=False)
        seconds = time.perf_counter() - start
        frames = sum(e["length"] for e in read_metadata(out)["episodes"])
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"frames_per_s": frames / seconds, "ray_start_s": ray_start_s}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--images", action="store_true", help="PNG images instead of video")
    parser.add_argument("--baselines", default="pinned,shared",
                        help="comma-separated, of: pinned, shared")
    parser.add_argument("--one", nargs=3, metavar=("BACKEND", "WORKERS", "CORES"),
                        help=argparse.SUPPRESS)  # internal: one configuration, in a subprocess
    args = parser.parse_args()
    if args.one:
        backend, workers, cores = args.one[0], int(args.one[1]), int(args.one[2])
        print(json.dumps(run_one(backend, workers, cores, args.episodes, args.images)))
        return
    all_cores = len(os.sched_getaffinity(0))
    if all_cores < 2:
        raise SystemExit("bench/scale.py needs at least 2 cores")
    baselines = tuple(args.baselines.split(","))
    if not baselines or not set(baselines) <= {"pinned", "shared"}:
        parser.error(f"--baselines {args.baselines!r}: give pinned, shared or pinned,shared")
    fps: dict[str, float] = {}
    ray_start: list[float] = []
    for baseline in baselines:
        for backend in ("local", "ray"):
            for workers in (1, 2):
                cores = workers if baseline == "pinned" else all_cores
                cmd = [sys.executable, __file__, "--episodes", str(args.episodes),
                       "--one", backend, str(workers), str(cores)]
                cmd += ["--images"] if args.images else []
                done = subprocess.run(cmd, check=True, capture_output=True, text=True)
                result = json.loads(done.stdout.strip().splitlines()[-1])
                fps[f"{baseline}_{backend}_{workers}"] = result["frames_per_s"]
                if backend == "ray":
                    ray_start.append(result["ray_start_s"])
    efficiency = {f"{b}_{k}": round(fps[f"{b}_{k}_2"] / (2 * fps[f"{b}_{k}_1"]), 3)
                  for b in baselines for k in ("local", "ray")}
    result = {"episodes": args.episodes, "cores": all_cores,
              "frames_per_s": {k: round(v, 1) for k, v in fps.items()},
              "efficiency": efficiency, "ray_start_s": round(max(ray_start), 1)}
    print(json.dumps(result))
    print("scale: " + ", ".join(
        f"{b} {k} {fps[f'{b}_{k}_1']:.0f} -> {fps[f'{b}_{k}_2']:.0f} frames/s "
        f"({efficiency[f'{b}_{k}']:.0%})" for b in baselines for k in ("local", "ray")))


if __name__ == "__main__":
    main()
