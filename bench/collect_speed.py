"""Collection and render throughput, side by side with bare rollouts of the same episodes.

    python bench/collect_speed.py [--episodes 20]

1. bare: the scripted expert with 3 cameras rendered, nothing written (one process);
2. collect: the same episodes recorded as a LeRobot dataset with video (`--workers 1`:
   one rollout process, the main process writing);
3. render: that dataset re-rendered through the dispatcher (mask+edge) with the sim and
   color backends, end to end (read + dispatch + write).
Prints one JSON object and a one-line summary.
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
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import run_episode


def bare_rollouts(episodes: int, sets: tuple[str, ...]) -> tuple[int, float]:
    frames, start = 0, time.perf_counter()
    envs = {s: RGBStackingEnv(object_set=s) for s in sets}
    for attempt in range(episodes):
        env = envs[sets[attempt % len(sets)]]
        expert = make_teacher("scripted")
        expert.bind(env)
        frames += run_episode(env, expert, seed=attempt, task=StackTask()).steps
    return frames, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    sets = ("cubes", "set1")
    work = Path(tempfile.mkdtemp(prefix="collect_speed_"))
    try:
        frames, bare_s = bare_rollouts(args.episodes, sets)
        start = time.perf_counter()
        dataset = collect(CollectConfig(out=str(work / "expert"), sets=sets,
                                        episodes=args.episodes), progress=False)
        collect_s = time.perf_counter() - start
        assert sum(e["length"] for e in read_metadata(dataset)["episodes"]) == frames
        render_s = {}
        for backend in ("sim", "color"):
            start = time.perf_counter()
            render_dataset(RenderConfig(input=str(dataset), out=str(work / backend),
                                        backend=backend), progress=False)
            render_s[backend] = time.perf_counter() - start
    finally:
        shutil.rmtree(work)
    result = {
        "episodes": args.episodes, "frames": frames,
        "bare_frames_per_s": round(frames / bare_s, 1),
        "collect_video_frames_per_s": round(frames / collect_s, 1),
        "collect_over_bare": round(bare_s / collect_s, 3),
        "render_frames_per_s": {b: round(frames / s, 1) for b, s in render_s.items()},
    }
    print(json.dumps(result))
    print(f"collect: {result['collect_video_frames_per_s']:.0f} frames/s with video vs "
          f"{result['bare_frames_per_s']:.0f} bare ({result['collect_over_bare']:.0%}); render "
          f"sim {result['render_frames_per_s']['sim']:.0f}, color "
          f"{result['render_frames_per_s']['color']:.0f} frames/s end to end")


if __name__ == "__main__":
    main()
