"""What the check before a dataset's rename costs: ``collect`` (video) timed whole, then
:func:`verify_dataset` alone on its result.

    python bench/verify_speed.py [--episodes 40] [--workers 2]

Prints one JSON object and a summary.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.verify import verify_dataset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        out = collect(CollectConfig(out=str(Path(tmp) / "d"), sets=("cubes", "set1"),
                                    episodes=args.episodes, workers=args.workers),
                      progress=False)
        collect_s = time.perf_counter() - start
        meta = open_dataset(out).meta
        lengths = [int(meta.episodes[i]["length"]) for i in range(meta.total_episodes)]
        start = time.perf_counter()
        verify_dataset(out, lengths)
        verify_s = time.perf_counter() - start
    frames = sum(lengths) * len(meta.video_keys)
    result = {"episodes": args.episodes, "camera_frames": frames, "collect_s": collect_s,
              "verify_s": verify_s, "verify_frames_per_s": frames / verify_s,
              "verify_share_of_collect": verify_s / collect_s}
    print(json.dumps(result))
    print(f"verify: {verify_s:.2f} s for {frames} camera frames ({frames / verify_s:.0f}/s), "
          f"{verify_s / collect_s:.1%} of collect's {collect_s:.1f} s")


if __name__ == "__main__":
    main()
