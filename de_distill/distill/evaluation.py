"""Closed-loop checks during training and fine-tuning: a policy's success rate per set (and
pair) over episodes whose seeds no collection uses."""

from __future__ import annotations

import numpy as np
import torch

from de_distill.dispatcher.programs import PROGRAM_OBJECTS, make_program
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.distill.policy_teacher import StudentTeacher
from de_distill.sim.env import RGBStackingEnv
from de_distill.sim.seeds import FINETUNE_SELECTION_SEED, SELECTION_SEED
from de_distill.sim.tasks import Task, parse_task
from de_distill.teachers.program_rollout import make_program_env, run_program
from de_distill.teachers.rollout import run_episode


def evaluate(policy: ExecutorPolicy, sets: tuple[str, ...], task: Task, episodes: int,
             seed: int = SELECTION_SEED, max_steps: int = 400) -> dict[str, float]:
    """Closed-loop success rate per set, episodes of at most ``max_steps`` (seeds disjoint
    from collection seeds)."""
    rates, threads = {}, torch.get_num_threads()
    torch.set_num_threads(1)  # batch-1 inference: more threads only contend with rendering
    for object_set in sets:
        env = RGBStackingEnv(object_set=object_set, max_steps=max_steps)
        student = StudentTeacher(policy)
        student.bind(env)
        wins = sum(run_episode(env, student, seed=seed + i, task=task).success
                   for i in range(episodes))
        rates[object_set] = wins / episodes
        env.close()
    torch.set_num_threads(threads)
    return rates


def evaluate_pairs(policy: ExecutorPolicy, pairs: tuple[str, ...], sets: tuple[str, ...],
                   episodes: int, seed: int = FINETUNE_SELECTION_SEED,
                   max_steps: int = 400) -> dict[str, dict[str, float]]:
    """Fine-tuning's closed-loop checks: success per pair and set."""
    return {pair: evaluate(policy, sets, parse_task(pair), episodes, seed=seed,
                           max_steps=max_steps)
            for pair in pairs}


def evaluate_programs(policy: ExecutorPolicy, programs: tuple[str, ...], sets: tuple[str, ...],
                      episodes: int, seed: int = FINETUNE_SELECTION_SEED,
                      call_steps: int = 400) -> dict[str, dict[str, float]]:
    """Fine-tuning's closed-loop program checks: success per program and set, each over its
    evaluation objects (``PROGRAM_OBJECTS``), calls switching on success."""
    rates, threads = {}, torch.get_num_threads()
    torch.set_num_threads(1)
    for name in programs:
        program = make_program(name, PROGRAM_OBJECTS[name])
        rates[name] = {}
        for object_set in sets:
            env = make_program_env(program, object_set, call_steps)
            student = StudentTeacher(policy)
            student.bind(env)
            wins = sum(run_program(env, student, program, seed=seed + i, switch="success",
                                   time_limit=call_steps).success for i in range(episodes))
            rates[name][object_set] = wins / episodes
            env.close()
    torch.set_num_threads(threads)
    return rates


def mean_success(rates: dict[str, dict[str, float]]) -> float:
    """The mean of :func:`evaluate_pairs`' (and :func:`evaluate_programs`') rates over every
    pair (program) and set."""
    return float(np.mean([r for per in rates.values() for r in per.values()]))
