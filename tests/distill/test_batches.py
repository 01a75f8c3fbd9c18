import torch

from de_distill.distill.batches import random_shift


def test_random_shift_moves_content_without_changing_it():
    images = torch.zeros(2, 1, 3, 16, 16, dtype=torch.uint8)
    images[:, :, :, 6:9, 6:9] = 255
    shifted = random_shift(images, 3, torch.Generator().manual_seed(0))
    assert shifted.shape == images.shape
    assert (shifted == 255).sum() == (images == 255).sum()  # a 3x3 block 3 px inside survives
    assert random_shift(images, 0, torch.Generator()).equal(images)
