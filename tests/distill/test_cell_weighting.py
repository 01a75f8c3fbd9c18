import numpy as np

from de_distill.distill.cell_weighting import failure_probabilities, success_weights


def test_inverse_success_weights_hand_computed():
    # cell a succeeded 1 of 2 times, b 1 of 4: 1/p = 2 and 4, scaled to mean 1
    weights = success_weights(np.array(["a", "a", "b"]), np.array(["a", "a", "b", "b", "b", "b"]),
                              np.array([True, False, True, False, False, False]))
    np.testing.assert_allclose(weights, [0.75, 0.75, 1.5])
    assert success_weights(np.array([], dtype=str), np.array(["a"]), np.array([False])).size == 0


def test_failure_probabilities_hand_computed():
    # a: 3 of 4 -> p = 4/6, b: 0 of 2 -> p = 1/4, c unvisited -> p = 1/2; weights 1 - p
    probabilities = failure_probabilities(
        ["a", "b", "c"], np.array(["a", "a", "b", "a", "b", "a"]),
        np.array([True, True, False, True, False, False]))
    assert list(probabilities) == ["a", "b", "c"]
    np.testing.assert_allclose(list(probabilities.values()), np.array([4, 9, 6]) / 19)
