import pytest
import torch
from torch import nn

from de_distill.distill.weight_average import WeightAverage


def _net(weight: float, bias: float) -> nn.Linear:
    net = nn.Linear(1, 1)
    with torch.no_grad():
        net.weight.fill_(weight)
        net.bias.fill_(bias)
    return net


def test_the_average_follows_the_weights_with_a_warm_up():
    net = _net(0.0, 10.0)
    average = WeightAverage(net, decay=0.5)
    expected = 0.0
    for update, value in enumerate((4.0, 8.0, 2.0, 6.0), start=1):
        with torch.no_grad():
            net.weight.fill_(value)
        average.update(net)
        keep = min(0.5, (1 + update) / (10 + update))  # 2/11, 3/12, 4/13, 5/14
        expected = keep * expected + (1 - keep) * value
    assert average.updates == 4
    assert average.averaged["weight"].item() == pytest.approx(expected, rel=1e-6)
    assert average.averaged["bias"].item() == pytest.approx(10.0, rel=1e-6)  # never moved
    assert expected == pytest.approx(5.1009, abs=1e-4)  # the same sum worked by hand


def test_an_average_rebuilt_from_its_state_goes_on_as_the_unbroken_one():
    net, values = _net(0.0, 1.0), (3.0, -1.0, 5.0, 2.0, 7.0)
    unbroken = WeightAverage(net, decay=0.8)
    for i, value in enumerate(values):
        with torch.no_grad():
            net.weight.fill_(value)
        unbroken.update(net)
        if i == 1:  # a resume: the average and its count as a checkpoint keeps them, or no count
            rebuilt = WeightAverage(net, 0.8, averaged=unbroken.averaged, updates=unbroken.updates)
            restarted = WeightAverage(net, 0.8, averaged=unbroken.averaged)
        elif i > 1:
            rebuilt.update(net)
            restarted.update(net)
    assert rebuilt.updates == unbroken.updates == 5
    assert torch.equal(rebuilt.averaged["weight"], unbroken.averaged["weight"])
    assert not torch.equal(restarted.averaged["weight"], unbroken.averaged["weight"])


def test_applied_swaps_the_average_in_and_its_own_weights_back():
    net = _net(1.0, 2.0)
    average = WeightAverage(net, decay=0.9, averaged={"weight": torch.full((1, 1), 5.0),
                                                      "bias": torch.full((1,), 6.0)})
    with average.applied(net) as own:
        assert net.weight.item() == 5.0 and net.bias.item() == 6.0
        assert own["weight"].item() == 1.0 and own["bias"].item() == 2.0
        assert net(torch.ones(1, 1)).item() == 11.0
    assert net.weight.item() == 1.0 and net.bias.item() == 2.0


def test_a_frozen_parameter_is_not_averaged_and_a_bad_decay_is_refused():
    net = _net(1.0, 2.0)
    net.bias.requires_grad_(False)
    assert set(WeightAverage(net, 0.9).averaged) == {"weight"}
    for decay in (0.0, 1.0, -0.5):
        with pytest.raises(ValueError, match="not in"):
            WeightAverage(net, decay)
