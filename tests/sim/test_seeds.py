import pytest

from de_distill.sim import seeds


def test_every_use_has_its_own_seed_range():
    ranges = sorted(seeds.SEED_RANGES.values(), key=lambda r: r.start)
    assert all(a.stop <= b.start for a, b in zip(ranges, ranges[1:], strict=False))
    starts = {"collect": seeds.COLLECT_SEED, "selection": seeds.SELECTION_SEED,
              "dagger": seeds.DAGGER_SEED, "finetune sweep": seeds.FINETUNE_SWEEP_SEED,
              "finetune selection": seeds.FINETUNE_SELECTION_SEED,
              "self-imitation": seeds.SELF_IMITATION_SEED, "eval": seeds.EVAL_SEED}
    assert {name: r.start for name, r in seeds.SEED_RANGES.items()} == starts


def test_rounds_stay_inside_their_ranges():
    dagger, own = seeds.SEED_RANGES["dagger"], seeds.SEED_RANGES["self-imitation"]
    assert all(seeds.dagger_seed(k, r, 2) in dagger and seeds.dagger_seed(k, r, 2) + 999 in dagger
               for k in range(15) for r in range(2))
    assert all(seeds.self_imitation_seed(k) + 999 in own for k in range(30))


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
