import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.augmentation import random_shift


def test_random_shift_moves_content_without_changing_it():
    images = torch.zeros(2, 1, 3, 16, 16, dtype=torch.uint8)
    images[:, :, :, 6:9, 6:9] = 255
    shifted = random_shift(images, 3, torch.Generator().manual_seed(0))
    assert shifted.shape == images.shape
    assert (shifted == 255).sum() == (images == 255).sum()  # a 3x3 block 3 px inside survives
    assert not shifted.equal(images)
    assert random_shift(images, 0, torch.Generator()).equal(images)


def _batch(config: ExecutorConfig) -> dict:
    images = torch.zeros(4, 3, config.image_size, config.image_size)
    images[:, :, 20:40, 20:40] = 1.0
    return {f"observation.images.{c}": images for c in config.cameras} | {
        "observation.state": torch.zeros(4, config.state_dim), "action": torch.zeros(4, 5)}


def test_the_policy_shifts_its_inputs_in_training_mode_only():
    """Whichever trainer calls forward() (de-distill's loops, LeRobot's), the views are
    shifted in train mode, by the config's amount, reproducibly from the seed; never in eval."""
    policy = ExecutorPolicy(ExecutorConfig(train_shift=3))
    batch = _batch(policy.config)

    def loss(seed: int) -> float:
        policy.seed_augmentation(seed)
        return float(policy.forward(batch)[0])

    policy.train()
    assert loss(1) == loss(1)
    assert len({loss(seed) for seed in range(4)}) > 1
    policy.eval()
    assert len({loss(seed) for seed in range(4)}) == 1
    policy.train()
    policy.config.train_shift = 0
    assert len({loss(seed) for seed in range(4)}) == 1
