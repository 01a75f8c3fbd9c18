"""Collection throughput with 1 and 2 workers, local processes and Ray actors, side by side.

    python bench/scale.py [--episodes 16] [--images]

Each configuration collects the same scripted-expert episodes (seeds 0..N-1, cubes and set1)
into a fresh LeRobot dataset; frames/s counts recorded frames over the wall time of
``collect`` (the Ray cluster is started once beforehand; its start-up is reported apart).
Scaling efficiency = frames/s with 2 workers / (2 x frames/s with 1). Prints one JSON object
and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import read_metadata


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--images", action="store_true", help="PNG images instead of video")
    args = parser.parse_args()
    import ray

    start = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    ray_start_s = time.perf_counter() - start
    work = Path(tempfile.mkdtemp(prefix="scale_"))
    fps: dict[str, float] = {}
    try:
        for backend in ("local", "ray"):
            for workers in (1, 2):
                name = f"{backend}_{workers}"
                start = time.perf_counter()
                out = collect(CollectConfig(out=str(work / name), sets=("cubes", "set1"),
                                            episodes=args.episodes, workers=workers,
                                            use_videos=not args.images,
                                            ray="local" if backend == "ray" else ""),
                              progress=False)
                seconds = time.perf_counter() - start
                frames = sum(e["length"] for e in read_metadata(out)["episodes"])
                fps[name] = frames / seconds
    finally:
        shutil.rmtree(work, ignore_errors=True)
        ray.shutdown()
    result = {"episodes": args.episodes, "frames_per_s": {k: round(v, 1) for k, v in fps.items()},
              "efficiency_local": round(fps["local_2"] / (2 * fps["local_1"]), 3),
              "efficiency_ray": round(fps["ray_2"] / (2 * fps["ray_1"]), 3),
              "ray_vs_local_2": round(fps["ray_2"] / fps["local_2"], 3),
              "ray_start_s": round(ray_start_s, 1)}
    print(json.dumps(result))
    print(f"scale: local {fps['local_1']:.0f} -> {fps['local_2']:.0f} frames/s "
          f"({result['efficiency_local']:.0%} efficiency), ray {fps['ray_1']:.0f} -> "
          f"{fps['ray_2']:.0f} ({result['efficiency_ray']:.0%})")


if __name__ == "__main__":
    main()
