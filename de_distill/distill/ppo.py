"""RL fine-tuning of a behaviour-cloned executor: PPO with a BC regulariser, all colour pairs.

Read top to bottom, CleanRL-style: every hyper-parameter lives in :class:`FinetuneConfig`.
One iteration rolls the stochastic executor out in ``num_envs`` processes for
``rollout_steps`` steps (random pair and object set per episode, the dispatcher making each
pair the same control problem), computes advantages with TorchRL's GAE on a privileged
critic, and takes ``epochs`` passes of clipped-surrogate updates with a penalty towards the BC
policy. Success is an absorbing state worth the maximal shaped reward forever, so ending an
episode by succeeding is never worse than hovering in the last stage.
"""

from __future__ import annotations

import json
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file
from torchrl.objectives.value.functional import generalized_advantage_estimate
from tqdm import tqdm

from de_distill.distill.actor_critic import ActorCritic
from de_distill.distill.checkpoints import load_optimizer, load_run_executor, save_checkpoint
from de_distill.distill.evaluation import evaluate_pairs, mean_success
from de_distill.distill.rl_env import PRIVILEGED_NAMES, make_vector_env
from de_distill.locking import writes_output
from de_distill.resume import report_run_complete
from de_distill.sim.task import ALL_PAIRS


@dataclass
class FinetuneConfig:
    """Everything a fine-tuning run needs (saved as ``RUN/finetune_config.json``)."""

    policy: str
    """Behaviour-cloned executor checkpoint (a ``RUN/best`` directory of ``de-distill train``)."""
    out: str
    """Run directory: ``best/`` and ``last/`` checkpoints, TensorBoard logs in ``tb/``."""
    pairs: tuple[str, ...] = tuple(p.name for p in ALL_PAIRS)
    """Colour pairs drawn per episode (``TOP-on-BOTTOM``)."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets drawn per episode."""
    steps: int = 100_000
    """Total environment steps (all environments together), rounded up to whole rollouts."""
    num_envs: int = 2
    """Environment processes (one per core)."""
    rollout_steps: int = 1024
    """Steps per environment between updates (2048 samples per update with 2 envs; 128
    gave updates too noisy to improve the policy's mean)."""
    epochs: int = 4
    """Passes over each rollout."""
    minibatches: int = 8
    """Minibatches per pass."""
    lr: float = 3e-4
    """Adam learning rate (actor head, log-std and critic)."""
    gamma: float = 0.99
    """Discount."""
    gae_lambda: float = 0.95
    """GAE trace decay."""
    clip: float = 0.2
    """PPO ratio clip."""
    pg_coef: float = 1.0
    """Weight of the clipped-surrogate (RL) term; 0 leaves only the regulariser."""
    vf_coef: float = 0.5
    """Weight of the value loss."""
    ent_coef: float = 0.0
    """Weight of the entropy bonus."""
    bc_coef: float = 1.0
    """Weight of the penalty towards the BC policy (velocity and grip-logit errors)."""
    bc_grip_weight: float = 0.1
    """Weight of the squared grip-logit error inside that penalty, relative to the squared
    velocity error (logits range over several units, velocities over [-1, 1])."""
    init_std: float = 0.2
    """Initial standard deviation of the velocity actions."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip."""
    critic_warmup: int = 2
    """First updates that train only the critic (the actor waits for useful advantages)."""
    max_steps: int = 400
    """Episode length, of rollouts and closed-loop checks alike."""
    eval_every: int = 20_000
    """Environment steps between evaluations (and checkpoints): the policy acting as it is
    saved, greedy velocities and its own grip rule (``grip_sampling``)."""
    eval_episodes: int = 2
    """Episodes per pair and evaluation set."""
    eval_sets: tuple[str, ...] = ()
    """Sets to evaluate on (default: ``sets``)."""
    seed: int = 0
    """Seed of the environments and of action sampling."""
    resume: bool = False
    """Continue from ``RUN/last``."""
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the run."""


def clipped_surrogate(log_ratio: torch.Tensor, advantages: torch.Tensor,
                      clip: float) -> torch.Tensor:
    """PPO's clipped policy loss, ``-mean(min(r A, clip(r, 1 - c, 1 + c) A))``."""
    ratio = log_ratio.exp()
    return -torch.min(ratio * advantages,
                      ratio.clamp(1 - clip, 1 + clip) * advantages).mean()


def absorbing_success(reward: torch.Tensor, success: torch.Tensor,
                      gamma: float) -> torch.Tensor:
    """Add the value of staying at the maximal shaped reward (1) forever to success steps."""
    return reward + success.float() * gamma / (1 - gamma)


def advantages(cfg: FinetuneConfig, values: torch.Tensor, next_values: torch.Tensor,
               rewards: torch.Tensor, done: torch.Tensor,
               terminated: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE advantages and value targets; tensors (envs, T); truncations bootstrap."""
    adv, target = generalized_advantage_estimate(
        cfg.gamma, cfg.gae_lambda, values[..., None], next_values[..., None],
        rewards[..., None], done[..., None], terminated[..., None])
    return adv[..., 0], target[..., 0]


def _obs_tensors(obs: dict[str, np.ndarray]) -> tuple[torch.Tensor, ...]:
    return (torch.from_numpy(obs["views"]), torch.from_numpy(obs["state"]),
            torch.from_numpy(obs["privileged"]))


def _true_next(obs: dict[str, np.ndarray], done: np.ndarray,
               info: dict) -> dict[str, np.ndarray]:
    """Observations after the step, with the final observation for episodes that ended."""
    if not done.any():
        return obs
    fixed = {k: v.copy() for k, v in obs.items()}
    for i in np.flatnonzero(done):
        for k in fixed:
            fixed[k][i] = info["final_obs"][i][k]
    return fixed


@writes_output("finetune", lambda cfg, *_, **__: cfg.out)
def finetune(cfg: FinetuneConfig, progress: bool = True) -> Path:
    """Fine-tune ``cfg.policy`` with PPO; returns the run directory (best in ``best/``).

    One function on purpose, as CleanRL writes its loops: set-up, resume, the loop and its
    checkpoints read top to bottom in the order they run.
    """
    from torch.utils.tensorboard import SummaryWriter

    run = Path(cfg.out)
    policy = load_run_executor(cfg.policy, run, cfg.resume)
    source = run / "last" if cfg.resume else Path(cfg.policy)
    torch.set_num_threads(1)  # small batches; the cores belong to the environments
    torch.manual_seed(cfg.seed)
    ac = ActorCritic(policy, len(PRIVILEGED_NAMES), cfg.init_std)
    optimizer = torch.optim.Adam(ac.trainable(), lr=cfg.lr)
    step, best, history = 0, -1.0, []
    if cfg.resume:
        ac.load_state_dict(load_file(source / "extra.safetensors"), strict=False)
        saved = load_optimizer(source, optimizer)
        step, best, history = saved["step"], saved["best"], saved["history"]
        if step >= cfg.steps:
            report_run_complete(run, "finetune_config.json", cfg, f"{step} env steps")
            return run
    run.mkdir(parents=True, exist_ok=True)
    (run / "finetune_config.json").write_text(json.dumps(asdict(cfg), indent=1))
    tb = SummaryWriter(run / "tb")
    envs = make_vector_env(cfg.num_envs, pairs=cfg.pairs, sets=cfg.sets,
                           representation=policy.config.representation,
                           backend=policy.config.backend, cameras=policy.config.cameras,
                           edge_method=policy.config.edge_method,
                           image_size=policy.config.image_size, max_steps=cfg.max_steps)
    n, t_len = cfg.num_envs, cfg.rollout_steps
    obs, _ = envs.reset(seed=cfg.seed + step)
    recent: deque[float] = deque(maxlen=50)
    returns = np.zeros(n)
    bar = tqdm(total=cfg.steps, initial=step, desc="finetune", unit="step", disable=not progress)
    update, next_eval = step // (n * t_len), (step // cfg.eval_every + 1) * cfg.eval_every
    start, first_step = time.time(), step

    def evaluate_and_checkpoint() -> None:
        nonlocal best
        rates = evaluate_pairs(ac.policy, cfg.pairs, cfg.eval_sets or cfg.sets,
                               cfg.eval_episodes, max_steps=cfg.max_steps)
        score = mean_success(rates)
        history.append({"step": step, "success": rates, "mean": score})
        tb.add_scalar("eval/success", score, step)
        if score > best:
            best = score
            save_checkpoint(run / "best", ac.policy)
        save_checkpoint(run / "last", ac.policy, optimizer,
                        {"step": step, "best": best, "history": history}, extra=ac.rl_state())

    try:
        if step == 0:  # the BC policy's own score: "best" never falls below it
            evaluate_and_checkpoint()
        while step < cfg.steps:
            # --- rollout ---------------------------------------------------------------
            buf = {k: [] for k in ("feat", "action", "logp", "value", "next_value", "reward",
                                   "done", "terminated", "privileged", "state")}
            for _ in range(t_len):
                views, state, privileged = _obs_tensors(obs)
                feat = ac.features(views, state)
                action, logp = ac.sample(feat)
                with torch.no_grad():
                    value = ac.value(privileged, state)
                obs, reward, terminated, truncated, info = envs.step(
                    ac.env_action(action).numpy())
                done = terminated | truncated
                _, next_state, next_priv = _obs_tensors(_true_next(obs, done, info))
                with torch.no_grad():
                    next_value = ac.value(next_priv, next_state)
                success = torch.from_numpy(terminated)  # episodes end early only on success
                reward_t = absorbing_success(torch.from_numpy(reward).float(), success,
                                             cfg.gamma)
                for k, v in (("feat", feat), ("action", action), ("logp", logp),
                             ("value", value), ("next_value", next_value),
                             ("reward", reward_t), ("done", torch.from_numpy(done)),
                             ("terminated", success), ("privileged", privileged),
                             ("state", state)):
                    buf[k].append(v)
                returns += reward
                for i in np.flatnonzero(done):
                    recent.append(float(info["final_info"]["success"][i]))
                    tb.add_scalar("episode/return", returns[i], step)
                    returns[i] = 0.0
                step += n
                bar.update(n)
            # --- update ----------------------------------------------------------------
            data = {k: torch.stack(v, dim=1) for k, v in buf.items()}  # (envs, T, ...)
            adv, target = advantages(cfg, data["value"], data["next_value"], data["reward"],
                                     data["done"], data["terminated"])
            flat = {k: v.flatten(0, 1) for k, v in data.items()} | {
                "adv": adv.flatten(), "target": target.flatten()}
            pg_coef = cfg.pg_coef if update >= cfg.critic_warmup else 0.0
            size = n * t_len
            for _ in range(cfg.epochs):
                for idx in torch.randperm(size).chunk(cfg.minibatches):
                    mb = {k: v[idx] for k, v in flat.items()}
                    a = (mb["adv"] - mb["adv"].mean()) / (mb["adv"].std() + 1e-8)
                    logp, entropy = ac.log_prob_entropy(mb["feat"], mb["action"])
                    pg = clipped_surrogate(logp - mb["logp"], a, cfg.clip)
                    vf = 0.5 * ((ac.value(mb["privileged"], mb["state"]) - mb["target"]) ** 2
                                ).mean()
                    bc = ac.bc_penalty(mb["feat"], cfg.bc_grip_weight)
                    loss = pg_coef * pg + cfg.vf_coef * vf - cfg.ent_coef * entropy.mean() \
                        + cfg.bc_coef * bc
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(ac.trainable(), cfg.max_grad_norm)
                    optimizer.step()
            update += 1
            for name, value in (("loss/policy", pg), ("loss/value", vf), ("loss/bc", bc),
                                ("loss/entropy", entropy.mean()),
                                ("policy/std", ac.log_std.exp().mean())):
                tb.add_scalar(name, value.item(), step)
            tb.add_scalar("speed/steps_per_s", (step - first_step) / (time.time() - start),
                          step)
            if recent:
                tb.add_scalar("episode/success", np.mean(recent), step)
                bar.set_postfix(success=f"{np.mean(recent):.0%}", best=f"{max(best, 0):.0%}")
            if step >= next_eval or step >= cfg.steps:
                next_eval += cfg.eval_every
                evaluate_and_checkpoint()
    finally:
        envs.close()
        bar.close()
        tb.close()
    return run
