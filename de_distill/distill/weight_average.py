"""An exponential moving average of a network's weights (Polyak averaging, as diffusion
policies keep one): the weights a run evaluates and publishes under ``train --ema-decay``.
The average of many steps' weights carries less of the last batches' noise than the last
step's weights do."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import nn


def trained_parameters(module: nn.Module) -> dict[str, torch.Tensor]:
    """``module``'s parameters that training changes: those the average covers and a
    checkpoint keeps beside it."""
    return {name: p for name, p in module.named_parameters() if p.requires_grad}


class WeightAverage:
    """The running average of ``module``'s trained parameters (buffers are left alone: they
    are not trained). Update ``n`` moves it by ``1 - d`` of the way to the weights, with
    ``d = min(decay, (1 + n) / (10 + n))``: the warm-up lets the average leave the initial
    weights quickly instead of holding them for about ``1 / (1 - decay)`` steps."""

    def __init__(self, module: nn.Module, decay: float,
                 averaged: dict[str, torch.Tensor] | None = None, updates: int = 0) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"weight-average decay {decay} is not in (0, 1)")
        self.decay, self.updates = decay, updates
        params = trained_parameters(module)
        start = averaged if averaged is not None else params
        self.averaged = {name: start[name].detach().to(p.device, copy=True)
                         for name, p in params.items()}

    def update(self, module: nn.Module) -> None:
        """Fold ``module``'s current weights into the average (after each optimiser step)."""
        self.updates += 1
        keep = min(self.decay, (1 + self.updates) / (10 + self.updates))
        with torch.no_grad():
            for name, p in trained_parameters(module).items():
                self.averaged[name].lerp_(p.detach(), 1.0 - keep)

    @contextmanager
    def applied(self, module: nn.Module) -> Iterator[dict[str, torch.Tensor]]:
        """``module`` holding the averaged weights inside the block (to evaluate or save
        it); yields a copy of its own weights, which it holds again after the block."""
        params = trained_parameters(module)
        own = {name: p.detach().clone() for name, p in params.items()}
        with torch.no_grad():
            for name, p in params.items():
                p.copy_(self.averaged[name])
        try:
            yield own
        finally:
            with torch.no_grad():
                for name, p in params.items():
                    p.copy_(own[name])
