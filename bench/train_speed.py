"""Behaviour-cloning throughput: samples/s of the executor at 3 cameras x 64x64 on 2 threads.

    python bench/train_speed.py [--steps 60] [--batch-size 256]

The real training step: sample from the in-memory uint8 cache, random shift, forward,
backward, AdamW; in float32 and under bfloat16 autocast (``--mixed-precision bf16``), without
augmentation, and with NCHW (instead of channels-last) convolutions, side by side.
Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.batches import frame_batch
from de_distill.distill.frame_cache import FrameCache


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = ExecutorConfig()
    n = 5000  # synthetic frames: the step is what is timed
    cache = FrameCache([torch.randint(0, 256, (n, 3, 3, 64, 64), dtype=torch.uint8)],
                       torch.randn(n, cfg.state_dim), torch.rand(n, 5) * 2 - 1)
    policy = ExecutorPolicy(cfg).train()
    optimizer = torch.optim.AdamW(policy.parameters(), 1e-3)
    gen = torch.Generator().manual_seed(0)
    rates = {}
    variants = {"fp32": (3, True, False), "bf16": (3, True, True),
                "fp32_no_augmentation": (0, True, False), "fp32_nchw": (3, False, False)}
    for name, (shift, channels_last, bf16) in variants.items():
        policy.net.channels_last = channels_last
        policy.config.train_shift = shift
        for i in range(args.steps + 5):
            if i == 5:
                start = time.perf_counter()
            idx = torch.randint(0, n, (args.batch_size,), generator=gen)
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                loss, _ = policy.forward(frame_batch(cache, idx, cfg.cameras))
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        rates[name] = args.steps * args.batch_size / (time.perf_counter() - start)
    result = {f"samples_per_s_{name}": round(rate, 1) for name, rate in rates.items()} | {
        "batch_size": args.batch_size, "threads": args.threads,
        "parameters": sum(p.numel() for p in policy.parameters())}
    print(json.dumps(result))
    print(f"bc: {rates['fp32']:.0f} samples/s float32, {rates['bf16']:.0f} bf16 autocast "
          f"(random shift; {rates['fp32_no_augmentation']:.0f} float32 without, "
          f"{rates['fp32_nchw']:.0f} with NCHW convolutions), batch {args.batch_size}, "
          f"{args.threads} threads")


if __name__ == "__main__":
    main()
