import pytest

from de_distill.sim import seeds


def test_ranges_are_ordered_and_disjoint():
    starts = [seeds.COLLECT_SEED, seeds.SELECTION_SEED, seeds.DAGGER_SEED,
              seeds.FINETUNE_SWEEP_SEED, seeds.FINETUNE_SELECTION_SEED, seeds.SELF_IMITATION_SEED,
              seeds.EVAL_SEED]
    assert starts == sorted(set(starts))


def test_dagger_rounds_of_every_process_get_their_own_seeds():
    one = [seeds.dagger_seed(k) for k in range(3)]
    assert one == [20_000, 21_000, 22_000]
    two = {seeds.dagger_seed(k, rank, 2) for k in range(3) for rank in range(2)}
    assert len(two) == 6
    last = seeds.dagger_seed(29)
    assert seeds.DAGGER_SEED <= last < last + 1000 <= seeds.FINETUNE_SWEEP_SEED
    with pytest.raises(ValueError, match="evaluation seeds"):
        seeds.dagger_seed(15, 0, 2)


def test_self_imitation_rounds_stay_below_the_evaluation_seeds():
    assert seeds.self_imitation_seed(1) == 71_000
    assert seeds.self_imitation_seed(29) + 1000 <= seeds.EVAL_SEED
    with pytest.raises(ValueError, match="evaluation seeds"):
        seeds.self_imitation_seed(30)
