"""Episode seed ranges: a seed fixes an episode's initial layout whatever the object set, so
each use of episodes starts its own range and no evaluation sees a layout that training saw."""

COLLECT_SEED = 0
"""Collection: attempt ``a`` uses seed ``COLLECT_SEED + a``."""
SELECTION_SEED = 10_000
"""Behaviour cloning's closed-loop checks that pick its best checkpoint."""
DAGGER_SEED = 20_000
"""DAgger rounds: see :func:`dagger_seed`."""
FINETUNE_SWEEP_SEED = 50_000
"""bench/finetune.py's before/after sweep."""
FINETUNE_SELECTION_SEED = 60_000
"""Fine-tuning's closed-loop checks: not BC's, whose layouts the BC checkpoint was picked on
(its score there is biased upwards, and fine-tuning would have to beat that)."""
SELF_IMITATION_SEED = 70_000
"""Self-imitation rounds: see :func:`self_imitation_seed`."""
EVAL_SEED = 100_000
"""Sweeps (``de-distill eval``) by default."""

SEED_RANGES: dict[str, range] = {
    "collect": range(COLLECT_SEED, SELECTION_SEED),
    "selection": range(SELECTION_SEED, DAGGER_SEED),
    "dagger": range(DAGGER_SEED, DAGGER_SEED + 30 * 1000),
    "finetune sweep": range(FINETUNE_SWEEP_SEED, FINETUNE_SELECTION_SEED),
    "finetune selection": range(FINETUNE_SELECTION_SEED, SELF_IMITATION_SEED),
    "self-imitation": range(SELF_IMITATION_SEED, SELF_IMITATION_SEED + 30 * 1000),
    "eval": range(EVAL_SEED, 2**31),
}
"""The seeds each use may take (collection: up to 10,000 attempts from seed 0)."""


def dagger_seed(round_index: int, rank: int = 0, processes: int = 1) -> int:
    """First seed of one process's DAgger round (room for 1000 episodes each, 30 in all)."""
    slot = round_index * processes + rank
    if slot >= 30:
        raise ValueError(f"DAgger round {round_index} of process {rank}/{processes} would reuse "
                         "evaluation seeds: use at most 30 rounds x processes")
    return DAGGER_SEED + 1000 * slot


def self_imitation_seed(round_index: int) -> int:
    """First seed of a self-imitation round (its environments' first resets; later episodes
    follow from their generators); room for 30 rounds before the evaluation seeds."""
    if round_index >= 30:
        raise ValueError(f"self-imitation round {round_index} would reuse evaluation seeds: "
                         "use at most 30 rounds")
    return SELF_IMITATION_SEED + 1000 * round_index
