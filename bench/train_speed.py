"""Behaviour-cloning throughput: samples/s of the executor at 3 cameras x 64x64 on 2 threads.

    python bench/train_speed.py [--steps 60] [--batch-size 256]

The real training step: sample from the in-memory uint8 cache, random shift, forward,
backward, AdamW. Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.bc import FrameCache, _batch


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = ExecutorConfig()
    cache = FrameCache.__new__(FrameCache)  # synthetic frames: the step is what is timed
    n = 5000
    cache.images = torch.randint(0, 256, (n, 3, 3, 64, 64), dtype=torch.uint8)
    cache.state = torch.randn(n, 8)
    cache.action = torch.rand(n, 5) * 2 - 1
    policy = ExecutorPolicy(cfg)
    optimizer = torch.optim.AdamW(policy.parameters(), 1e-3)
    gen = torch.Generator().manual_seed(0)
    rates = {}
    for shift in (0, 3):
        for i in range(args.steps + 5):
            if i == 5:
                start = time.perf_counter()
            idx = torch.randint(0, n, (args.batch_size,), generator=gen)
            loss, _ = policy.forward(_batch(cache, idx, cfg.cameras, shift, gen))
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        rates[shift] = args.steps * args.batch_size / (time.perf_counter() - start)
    result = {"samples_per_s": round(rates[3], 1), "samples_per_s_no_augmentation":
              round(rates[0], 1), "batch_size": args.batch_size, "threads": args.threads,
              "parameters": sum(p.numel() for p in policy.parameters())}
    print(json.dumps(result))
    print(f"bc: {rates[3]:.0f} samples/s with random shift ({rates[0]:.0f} without), "
          f"batch {args.batch_size}, {args.threads} threads")


if __name__ == "__main__":
    main()
