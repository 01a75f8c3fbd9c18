"""Behaviour cloning from the memory and the disk frame cache: samples/s, peak memory, scale.

    python bench/frame_cache.py [--dataset outputs/demo/teacher_views] [--scales 1,4,16]
                                [--steps 40] [--dir /tmp/de_distill_cache_bench]

Rows, each in a fresh process (its peak RSS is its own):
- ``dataset``: the frame cache of ``--dataset`` built both ways (decode time, peak RSS), then
  the same seeded training steps from each: samples/s and whether the weights agree bit for
  bit.
- ``scale``: synthetic episodes (400 frames of 3 x 64x64 views, the demo's shape) at 1x, 4x and
  16x the demo's frame count, written into a disk cache episode by episode (build time), then
  the executor's real training step (sample, random shift, forward, backward, AdamW): samples/s
  and peak RSS; the memory cache beside it wherever its frames take at most half the RAM.
Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.batches import frame_batch
from de_distill.distill.frame_cache import FlatFile, FrameCache, available_memory
from de_distill.sim.env import STATE_NAMES

DEMO_FRAMES = 28_379
"""Frames of ``make demo``'s rendered views (200 teacher episodes)."""
EPISODE = 400
FRAME_SHAPE = (3, 3, 64, 64)


def _peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # KB on Linux


def _steps(cache: FrameCache, steps: int, batch_size: int, seed: int = 0) -> tuple[float, bytes]:
    """samples/s of ``steps`` seeded training steps (after 3 warm-up steps) and the weights."""
    torch.manual_seed(seed)
    cfg = ExecutorConfig()
    policy = ExecutorPolicy(cfg).train()
    policy.seed_augmentation(seed)
    optimizer = torch.optim.AdamW(policy.parameters(), 1e-3)
    gen = torch.Generator().manual_seed(seed)
    for i in range(steps + 3):
        if i == 3:
            start = time.perf_counter()
        idx = torch.randint(0, len(cache), (batch_size,), generator=gen)
        loss, _ = policy(frame_batch(cache, idx, cfg.cameras))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    rate = steps * batch_size / (time.perf_counter() - start)
    return rate, b"".join(p.detach().numpy().tobytes() for p in policy.parameters())


def _synthetic(frames: int, kind: str, directory: Path) -> tuple[FrameCache, float]:
    """A cache of ``frames`` synthetic frames, written episode by episode; its build time."""
    rng = np.random.default_rng(0)
    block = rng.integers(0, 256, (EPISODE, *FRAME_SHAPE), dtype=np.uint8)
    state = rng.standard_normal((frames, len(STATE_NAMES))).astype(np.float32)
    action = rng.uniform(-1, 1, (frames, 5)).astype(np.float32)
    start = time.perf_counter()
    if kind == "memory":
        images: torch.Tensor | FlatFile = torch.empty((frames, *FRAME_SHAPE), dtype=torch.uint8)
    else:
        directory.mkdir(parents=True, exist_ok=True)
        images = FlatFile(directory / "images.u8", np.uint8, FRAME_SHAPE, frames)
    for first in range(0, frames, EPISODE):
        episode = np.roll(block, first // EPISODE, axis=0)[:frames - first]
        if kind == "memory":
            images[first:first + len(episode)] = torch.from_numpy(episode)
        else:
            images.write(first, episode)
    if kind == "disk":
        images.sync()
    cache = FrameCache([images], torch.from_numpy(state), torch.from_numpy(action),
                       directory if kind == "disk" else None)
    return cache, time.perf_counter() - start


def child(args: argparse.Namespace) -> dict:
    """One row, in this process."""
    directory = Path(args.dir) / f"{args.row}_{args.kind}_{args.scale}"
    shutil.rmtree(directory, ignore_errors=True)
    torch.set_num_threads(args.threads)
    if args.row == "dataset":
        from de_distill.datasets.reading import open_dataset
        from de_distill.sim.arena import CAMERA_NAMES

        dataset = open_dataset(args.dataset)
        start = time.perf_counter()
        cache = FrameCache.build(dataset, CAMERA_NAMES, args.kind, directory)
        build = time.perf_counter() - start
    else:
        cache, build = _synthetic(int(round(args.scale * DEMO_FRAMES)), args.kind, directory)
    rate, weights = _steps(cache, args.steps, args.batch_size)
    cache.close()
    shutil.rmtree(directory, ignore_errors=True)
    return {"row": args.row, "cache": args.kind, "scale": args.scale, "frames": len(cache),
            "raw_gb": round(len(cache) * int(np.prod(FRAME_SHAPE)) / 1e9, 2),
            "build_s": round(build, 1), "samples_per_s": round(rate, 1),
            "peak_rss_gb": round(_peak_rss_gb(), 2),
            "weights_sha": hashlib.sha256(weights).hexdigest()[:12]}


def _run_child(args: argparse.Namespace, **row) -> dict:
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in (vars(args) | row).items()
             if v is not None and k not in ("scales", "child")]
    done = subprocess.run([sys.executable, __file__, "--child", *flags], capture_output=True,
                          text=True)
    if done.returncode:
        raise RuntimeError(f"row {row} failed: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--dataset", default=None, help="rendered views to build caches of")
    parser.add_argument("--scales", default="1,4,16")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--dir", default="/tmp/de_distill_cache_bench")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--row", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--kind", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--scale", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args)))
        return
    rows = []
    if args.dataset:
        for kind in ("memory", "disk"):
            rows.append(_run_child(args, row="dataset", kind=kind, scale=1.0))
    for scale in (float(s) for s in args.scales.split(",")):
        kinds = ["disk"]
        if scale * DEMO_FRAMES * np.prod(FRAME_SHAPE) <= 0.5 * available_memory():
            kinds.insert(0, "memory")
        for kind in kinds:
            rows.append(_run_child(args, row="scale", kind=kind, scale=scale))
    print(json.dumps({"rows": rows, "steps": args.steps, "batch_size": args.batch_size,
                      "threads": args.threads}))
    pairs = {}
    for row in rows:
        pairs.setdefault((row["row"], row["scale"]), {})[row["cache"]] = row
    summary = []
    for (name, scale), by_kind in pairs.items():
        disk = by_kind["disk"]
        text = (f"{name} {scale:g}x ({disk['raw_gb']} GB): disk {disk['samples_per_s']:.0f} "
                f"samples/s, peak RSS {disk['peak_rss_gb']} GB, built in {disk['build_s']} s")
        if "memory" in by_kind:
            memory = by_kind["memory"]
            text += (f"; memory {memory['samples_per_s']:.0f} samples/s "
                     f"(disk {disk['samples_per_s'] / memory['samples_per_s']:.2f}x), "
                     f"peak RSS {memory['peak_rss_gb']} GB, same weights: "
                     f"{memory['weights_sha'] == disk['weights_sha']}")
        summary.append(text)
    print("frame cache: " + " | ".join(summary))


if __name__ == "__main__":
    main()
