"""Collection and render throughput, side by side with bare rollouts of the same episodes.

    python bench/collect_speed.py [--episodes 20] [--writer-episodes 10]

1. bare: the scripted expert with 3 cameras rendered, nothing written (one process);
2. collect: the same episodes recorded as a LeRobot dataset with video (`--workers 1`:
   one rollout process, the main process writing);
3. render: that dataset re-rendered through the dispatcher (mask+edge) with the sim and
   color backends, end to end (read + dispatch + write);
4. writers alone: ``--writer-episodes`` episodes (the first ten recorded, repeated) written
   again by LeRobot's per-frame API and by our whole-episode writer, CPU time per frame
   side by side (LeRobot's writer appends each episode's videos to one growing file, so
   its cost per frame grows with the episodes).
Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.features import LEROBOT_COLUMNS
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.datasets.recording import DatasetWriter, read_metadata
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


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def writer_cpu_per_frame(dataset: Path, work: Path, episodes: int) -> dict[str, float]:
    """CPU ms per frame of LeRobot's per-frame writer and of ours, on the same ``episodes``
    (the dataset's first ten, repeated)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = open_dataset(dataset)
    features = {k: {**v, "shape": tuple(v["shape"])} for k, v in source.meta.features.items()
                if k not in LEROBOT_COLUMNS}
    for v in features.values():
        v.pop("info", None)
    first = [{k: v for k, v in read_episode(source, e).items() if k in features}
             for e in range(min(10, source.num_episodes))]
    data = [first[e % len(first)] for e in range(episodes)]
    frames = sum(len(d["action"]) for d in data)
    task = "stack red on blue"
    start = _cpu_s()
    lerobot = LeRobotDataset.create("local/per_frame", fps=20, features=features,
                                    root=work / "per_frame", use_videos=True,
                                    rgb_encoder=DatasetWriter.video_encoder("h264"))
    for episode in data:
        for t in range(len(episode["action"])):
            lerobot.add_frame({k: v[t] for k, v in episode.items()} | {"task": task})
        lerobot.save_episode(parallel_encoding=False)
    lerobot.finalize()
    middle = _cpu_s()
    ours = DatasetWriter(work / "whole", "local/whole", 20, features, use_videos=True)
    for episode in data:
        ours.add_episode(episode, task, {})
    ours.finish({})
    end = _cpu_s()
    return {"lerobot_per_frame": round((middle - start) / frames * 1000, 2),
            "whole_episode": round((end - middle) / frames * 1000, 2)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--writer-episodes", type=int, default=10,
                        help="episodes each writer writes in step 4")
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
        writer_ms = writer_cpu_per_frame(dataset, work, args.writer_episodes)
    finally:
        shutil.rmtree(work)
    result = {
        "episodes": args.episodes, "frames": frames,
        "bare_frames_per_s": round(frames / bare_s, 1),
        "collect_video_frames_per_s": round(frames / collect_s, 1),
        "collect_over_bare": round(bare_s / collect_s, 3),
        "render_frames_per_s": {b: round(frames / s, 1) for b, s in render_s.items()},
        "writer_episodes": args.writer_episodes, "writer_cpu_ms_per_frame": writer_ms,
    }
    print(json.dumps(result))
    print(f"collect: {result['collect_video_frames_per_s']:.0f} frames/s with video vs "
          f"{result['bare_frames_per_s']:.0f} bare ({result['collect_over_bare']:.0%}); render "
          f"sim {result['render_frames_per_s']['sim']:.0f}, color "
          f"{result['render_frames_per_s']['color']:.0f} frames/s end to end; writer CPU "
          f"{writer_ms['whole_episode']} ms/frame vs LeRobot's per-frame "
          f"{writer_ms['lerobot_per_frame']}")


if __name__ == "__main__":
    main()
