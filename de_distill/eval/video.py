"""MP4 videos of rollouts: the RGB view beside what the policy sees."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from de_distill.datasets.episode_writer import encode_video
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.tasks import Task
from de_distill.teachers.base import Teacher
from de_distill.teachers.rollout import act_checked


def write_mp4(path: str | Path, frames: list[np.ndarray], fps: int = 20) -> Path:
    """Write RGB uint8 frames (H, W, 3) as an H.264 MP4 that players show (4:2:0, even size),
    with the datasets' encoder; the file appears only when complete."""
    from de_distill.datasets.lerobot_internals import RGBEncoderConfig

    if not frames:
        raise ValueError("no frames to write")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial.mp4")
    h, w = frames[0].shape[:2]
    even = np.stack([frame[: h - h % 2, : w - w % 2] for frame in frames])
    encode_video(even, tmp, fps, RGBEncoderConfig(vcodec="h264", pix_fmt="yuv420p", g=fps, crf=23))
    tmp.replace(path)
    return path


def _stack_rows(rows: list[np.ndarray]) -> np.ndarray:
    """Rows one above the other, each scaled (nearest pixel) to the widest: an executor's
    views can be larger than the cameras' images (``render --image-size``)."""
    width = max(row.shape[1] for row in rows)
    return np.concatenate([row if row.shape[1] == width else cv2.resize(
        row, (width, round(row.shape[0] * width / row.shape[1])),
        interpolation=cv2.INTER_NEAREST) for row in rows], axis=0)


def rollout_video(path: Path, env: RGBStackingEnv, policy: Teacher, task: Task,
                  seed: int, scale: int = 2) -> tuple[Path, bool]:
    """One episode: top row the benchmark cameras' RGB, bottom row the policy's inputs (if it
    has a dispatcher; every camera it reads). Returns the file and whether the episode succeeded."""
    obs, info = env.reset(seed=seed, options={"task": task})
    policy.reset(task)
    frames = []
    for step in range(env.config.max_steps):
        rows = [np.concatenate([obs[c] for c in CAMERA_NAMES], axis=1)]
        inputs = getattr(policy, "inputs", None)
        if inputs is not None and getattr(policy, "uses_dispatcher", False):
            views = inputs(obs)
            rows.append(np.concatenate(list(views.values()), axis=1))  # its cameras, wrist too
        frame = _stack_rows(rows)
        frames.append(frame.repeat(scale, axis=0).repeat(scale, axis=1))
        obs, _, terminated, truncated, info = env.step(act_checked(policy, obs, step))
        if terminated or truncated:
            break
    return write_mp4(path, frames), bool(info["success"])
