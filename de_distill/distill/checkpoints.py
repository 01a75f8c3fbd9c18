"""Checkpoint and optimiser I/O: LeRobot-format policy directories written atomically and
checked before they are published, optimiser state in safetensors, run start-up checks."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.policy_teacher import load_policy
from de_distill.distill.processor_executor import make_de_executor_pre_post_processors
from de_distill.distill.weight_average import trained_parameters


def save_checkpoint(path: Path, policy: ExecutorPolicy, optimizer=None,
                    state: dict | None = None,
                    extra: dict[str, torch.Tensor] | None = None) -> None:
    """Write a checkpoint directory atomically (beside it, then rename).

    The policy in LeRobot's format, its processors included (``lerobot-eval --policy.path``
    runs it); with ``optimizer``, its state (safetensors) and ``state`` (JSON) for resuming;
    ``extra`` tensors (e.g. an RL critic) in ``extra.safetensors``.
    """
    tmp = path.with_name(path.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    policy.save_pretrained(tmp)
    write_processors(tmp, policy.config)
    if extra:
        save_file({k: v.detach().contiguous() for k, v in extra.items()},
                  tmp / "extra.safetensors")
    if optimizer is not None:
        tensors, meta = {}, {"param_groups": optimizer.state_dict()["param_groups"]}
        for pid, values in optimizer.state_dict()["state"].items():
            for key, value in values.items():
                tensors[f"{pid}.{key}"] = torch.as_tensor(value).clone()
        save_file(tensors, tmp / "optimizer.safetensors")
        (tmp / "train_state.json").write_text(json.dumps(meta | (state or {})))
    check_checkpoint(tmp, policy, optimizer is not None)
    old = path.with_name(path.name + ".old")
    if path.exists():
        path.replace(old)
    tmp.replace(path)
    shutil.rmtree(old, ignore_errors=True)


def write_processors(path: Path, config) -> None:
    """Write the policy's LeRobot pre- and post-processor (``policy_preprocessor.json``, ...)
    into checkpoint directory ``path``."""
    for processor in make_de_executor_pre_post_processors(config):
        processor.save_pretrained(path)


def migrate_checkpoint(path: str | Path) -> Path:
    """Give a checkpoint saved before de-distill wrote processors its LeRobot processors (so
    ``lerobot-eval --policy.path`` runs it); its weights and config are not touched. The
    processor files are written beside, then moved in."""
    root = Path(path)
    policy = load_policy(root)
    tmp = root.with_name(root.name + ".processors")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    write_processors(tmp, policy.config)
    for file in sorted(tmp.iterdir()):
        file.replace(root / file.name)
    tmp.rmdir()
    return root


def check_checkpoint(path: Path, policy: ExecutorPolicy, resumable: bool) -> None:
    """Refuse to publish a checkpoint directory that does not load back to ``policy``'s
    weights (and, if ``resumable``, whose optimizer state and training state do not read)."""
    try:
        loaded = load_policy(path).state_dict()
        if resumable:
            load_file(path / "optimizer.safetensors")
            json.loads((path / "train_state.json").read_text())
    except Exception as exc:  # whatever broke the files: the checkpoint is not kept
        raise RuntimeError(f"checkpoint {path} does not load back ({exc}); the previous "
                           "checkpoint was kept: run again with --resume") from None
    mine = policy.state_dict()
    if loaded.keys() != mine.keys() or not all(
            torch.equal(loaded[k], mine[k].detach().cpu()) for k in mine):
        raise RuntimeError(f"checkpoint {path} loads back with other weights; the previous "
                           "checkpoint was kept: run again with --resume")


def load_optimizer(path: Path, optimizer) -> dict:
    """Restore ``optimizer`` from a checkpoint; returns the saved training state."""
    meta = json.loads((path / "train_state.json").read_text())
    tensors = load_file(path / "optimizer.safetensors")
    state: dict = {}
    for name, value in tensors.items():
        pid, key = name.split(".", 1)
        state.setdefault(int(pid), {})[key] = value
    optimizer.load_state_dict({"state": state, "param_groups": meta.pop("param_groups")})
    return meta


def trained_weights_extra(weights: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A checkpoint's ``extra`` tensors keeping the trained weights of a run that publishes
    their average (``train --ema-decay``), for :func:`load_trained_weights`."""
    return {f"trained.{name}": value for name, value in weights.items()}


def load_trained_weights(path: Path, policy: ExecutorPolicy) -> None:
    """Give ``policy`` the trained weights checkpoint ``path`` keeps beside the averaged ones
    it publishes; refused unless they are every parameter's."""
    prefix = "trained."
    trained = {name[len(prefix):]: value
               for name, value in load_file(path / "extra.safetensors").items()
               if name.startswith(prefix)}
    if trained.keys() != trained_parameters(policy).keys():
        raise RuntimeError(f"{path} does not keep the trained weights of this network; "
                           "resume from a checkpoint of the same run")
    policy.load_state_dict(trained, strict=False)  # parameters only: the buffers are last/'s


def load_run_executor(policy: str, run: Path, resume: bool) -> ExecutorPolicy:
    """The executor a fine-tuning run starts from: ``policy``, or ``run/last`` to resume;
    refuses a run that exists without ``resume``, a resume with nothing to resume, a
    monolithic policy, an action-chunking one and one reading the state's change."""
    if (run / "last").exists() and not resume:
        raise FileExistsError(f"{run} already has a run; pass --resume or choose a new --out")
    if resume and not (run / "last").exists():
        raise FileNotFoundError(f"nothing to resume in {run}: no {run / 'last'}")
    executor = load_policy(run / "last" if resume else policy)
    if not isinstance(executor, ExecutorPolicy) or executor.config.representation == "rgb":
        raise ValueError(f"{policy} is a monolithic policy; fine-tuning needs a D/E "
                         "executor (de-distill train --arch executor)")
    if executor.config.chunk_size > 1:
        raise ValueError(f"{policy} predicts chunks of {executor.config.chunk_size} actions; "
                         "fine-tuning learns one action a frame: fine-tune an executor "
                         "trained without --chunk-size")
    if executor.config.state_delta:
        raise ValueError(f"{policy} reads the state's change over {executor.config.state_delta} "
                         "steps; fine-tuning gives one frame's state: fine-tune an executor "
                         "trained without --state-delta")
    return executor
