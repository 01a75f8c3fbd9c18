"""Self-imitation's rollouts: the executor explores in the fine-tuning environments and
every executor call that succeeded (a single pair's episode is one call) is kept with its
frames, its cell and the round's counts - what :mod:`self_imitation`'s loop trains on."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch
from tqdm import tqdm

from de_distill.distill.cell_weighting import cell_counts
from de_distill.distill.modeling_executor import ExecutorPolicy, with_grip
from de_distill.distill.rl_env import cell_key, make_vector_env

if TYPE_CHECKING:
    from de_distill.distill.self_imitation import SelfImitationConfig


def successful_episodes(frames: list, success: list[bool]) -> list:
    """The episodes (or calls) whose return (success) is 1: RWR's weights for a 0/1 return."""
    return [episode for episode, won in zip(frames, success, strict=True) if won]


@torch.no_grad()
def explore(policy: ExecutorPolicy, views: torch.Tensor, state: torch.Tensor, noise: float,
            generator: torch.Generator) -> torch.Tensor:
    """Exploration actions (B, 5): velocities tanh-mean + N(0, noise^2) clipped to [-1, 1],
    grip closed (+1) with the policy's probability, open (-1) otherwise.

    ``views``: uint8 (B, cameras, H, W, 3) as the environment gives them.
    """
    velocity, logit = policy.net(views.permute(0, 1, 4, 2, 3), policy.normalise_state(state))
    velocity = velocity + noise * torch.randn(velocity.shape, generator=generator)
    return with_grip(velocity.clamp(-1, 1), torch.sigmoid(logit), generator)


def rollout_round(policy: ExecutorPolicy, cfg: SelfImitationConfig, seed: int,
                  generator: torch.Generator, progress: bool,
                  cell_weights: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """Roll out ``cfg.episodes`` episodes (cells drawn uniformly, or by ``cell_weights``; a
    ``cfg.program_fraction`` share of them ``cfg.programs``); returns the frames of every
    executor call that succeeded (of every call, labelled by the expert, with
    ``cfg.relabel``: ``images`` uint8 (n, cameras, H, W, 3), ``state``, ``action``, ``cell``
    ``SET/JOB``, JOB a pair or ``PROGRAM:K``), every call's
    ``episode_cell`` and ``episode_success`` (a single pair's episode is one call), and the
    round's ``env_steps``."""
    envs = make_vector_env(cfg.num_envs, pairs=cfg.pairs, sets=cfg.sets,
                           representation=policy.config.representation,
                           backend=policy.config.backend, cameras=policy.config.cameras,
                           edge_method=policy.config.edge_method,
                           image_size=policy.config.image_size, max_steps=cfg.max_steps,
                           cell_weights=cell_weights, programs=cfg.programs,
                           program_fraction=cfg.program_fraction,
                           expert_labels=bool(cfg.relabel), switch_starts=cfg.switch_starts)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # batch-of-two inference: the cores belong to the environments
    running: list[list[tuple]] = [[] for _ in range(cfg.num_envs)]
    calls: list[tuple[list[tuple], str, bool]] = []  # (frames, cell, success) per ended call
    episodes, env_steps = 0, 0
    bar = tqdm(total=cfg.episodes, desc="rollouts", unit="ep", disable=not progress)
    try:
        obs, info = envs.reset(seed=seed)
        while episodes < cfg.episodes:
            action = explore(policy, torch.from_numpy(obs["views"]),
                             torch.from_numpy(obs["state"]), cfg.noise, generator)
            label = (info["expert_action"].astype(np.float32) if cfg.relabel
                     else action.numpy())
            for i in range(cfg.num_envs):
                running[i].append((obs["views"][i].copy(), obs["state"][i].copy(), label[i]))
            obs, _, terminated, truncated, info = envs.step(action.numpy())
            env_steps += cfg.num_envs
            done = terminated | truncated
            for i in range(cfg.num_envs):
                step_info = info["final_info"] if done[i] else info  # same-step autoreset
                if step_info["call_end"][i] >= 0:
                    calls.append((running[i], cell_key(step_info["object_set"][i],
                                                       step_info["ended_job"][i]),
                                  bool(step_info["call_end"][i])))
                    running[i] = []
                if done[i] and episodes < cfg.episodes:
                    episodes += 1
                    bar.update()
                    bar.set_postfix(calls=f"{np.mean([won for *_, won in calls]):.0%}")
    finally:
        envs.close()
        bar.close()
        torch.set_num_threads(threads)
    won = successful_episodes([(frames, cell) for frames, cell, _ in calls],
                              [success or bool(cfg.relabel) for *_, success in calls])
    kept = [frame for frames, _ in won for frame in frames]
    cams, size = len(policy.config.cameras), policy.config.image_size
    arrays = {
        "images": np.stack([f[0] for f in kept]) if kept
        else np.zeros((0, cams, size, size, 3), np.uint8),
        "state": np.stack([f[1] for f in kept]) if kept
        else np.zeros((0, policy.config.state_dim), np.float32),
        "action": np.stack([f[2] for f in kept]) if kept else np.zeros((0, 5), np.float32),
        "cell": np.repeat(np.array([c for _, c in won], dtype=np.str_),
                          [len(frames) for frames, _ in won]),
    }
    return arrays | {"episode_cell": np.array([c for _, c, _ in calls], dtype=np.str_),
                     "episode_success": np.array([w for *_, w in calls], dtype=bool),
                     "env_steps": np.array(env_steps)}


def rollout_summary(kept: dict[str, np.ndarray]) -> dict:
    """A round's episodes, successes, environment steps and [successes, episodes] per cell."""
    success = kept["episode_success"]
    cells = sorted(set(kept["episode_cell"]))
    successes, episodes = cell_counts(cells, kept["episode_cell"], success)
    return {"rollout_episodes": len(success), "rollout_successes": int(success.sum()),
            "rollout_env_steps": int(kept["env_steps"]),
            "rollout_cells": {c: [int(s), int(n)]
                              for c, s, n in zip(cells, successes, episodes, strict=True)}}
