"""Scene backgrounds of the robustness study: floor, walls, ground and light, as a family.

``--condition background:train`` and ``background:heldout`` draw one look per episode from
two disjoint families (``background`` alone is the held-out one: a robustness figure is
measured on looks nothing was trained or tuned on). Each family holds plain, busy and
dimly or brightly lit looks, and walls that share a task colour (red, green, blue), the
hardest case for a colour dispatcher. Floors keep their saturation low: an object on a floor
of its own hue has no colour contrast left for any colour-based segmenter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Texture:
    """A MuJoCo builtin 2-D texture (``checker``, ``gradient`` or ``flat`` with speckles)."""

    builtin: str
    rgb1: tuple[float, float, float]
    rgb2: tuple[float, float, float]
    repeat: int = 1
    """Tiles across the basket floor."""
    speckle: float = 0.0
    """For ``flat``: the fraction of pixels speckled in ``rgb2`` (0: none)."""


@dataclass(frozen=True)
class Background:
    """One look of everything that is not the robot or a prop."""

    name: str
    floor: Texture | tuple[float, float, float]
    """Basket floor: a texture, or a plain colour."""
    walls: tuple[float, float, float]
    """Basket walls (plain colour)."""
    ground: tuple[float, float, float]
    """The plane under and around the basket."""
    light: float = 0.5
    """Diffuse intensity of the top light and the headlight (0.5: the plain scene's)."""
    ambient: float = 0.35
    """Headlight ambient intensity (0.35: the plain scene's)."""


PLAIN = Background("plain", floor=(0.45, 0.45, 0.48), walls=(0.45, 0.45, 0.48),
                   ground=(0.3, 0.32, 0.35))
"""The benchmark's own look (``--condition none``)."""

TRAIN_BACKGROUNDS: tuple[Background, ...] = (
    Background("wood-checker", Texture("checker", (0.55, 0.35, 0.2), (0.85, 0.8, 0.6), 6),
               walls=(0.55, 0.35, 0.2), ground=(0.2, 0.3, 0.5)),
    Background("blue-walls", (0.7, 0.68, 0.62), walls=(0.1, 0.2, 0.85), ground=(0.25, 0.25, 0.3)),
    Background("grey-speckle", Texture("flat", (0.5, 0.5, 0.5), (0.15, 0.15, 0.15), 4, 0.2),
               walls=(0.35, 0.35, 0.35), ground=(0.6, 0.6, 0.6)),
    Background("dim-sand", (0.6, 0.55, 0.42), walls=(0.5, 0.45, 0.35), ground=(0.3, 0.25, 0.2),
               light=0.3, ambient=0.2),
    Background("sage-gradient", Texture("gradient", (0.45, 0.55, 0.45), (0.3, 0.35, 0.3)),
               walls=(0.15, 0.6, 0.2), ground=(0.1, 0.2, 0.1)),
)
"""Looks that training data and tuning may use."""

HELDOUT_BACKGROUNDS: tuple[Background, ...] = (
    Background("red-walls", (0.8, 0.8, 0.78), walls=(0.85, 0.1, 0.1), ground=(0.2, 0.2, 0.2)),
    Background("fine-checker", Texture("checker", (0.1, 0.1, 0.1), (0.9, 0.9, 0.9), 12),
               walls=(0.9, 0.9, 0.9), ground=(0.5, 0.45, 0.4)),
    Background("bright-white", (0.9, 0.9, 0.88), walls=(0.95, 0.95, 0.92),
               ground=(0.85, 0.85, 0.85), light=0.7, ambient=0.5),
    Background("plum-speckle", Texture("flat", (0.45, 0.38, 0.48), (0.8, 0.75, 0.8), 5, 0.3),
               walls=(0.4, 0.2, 0.45), ground=(0.15, 0.1, 0.15)),
    Background("teal-dusk", Texture("gradient", (0.35, 0.45, 0.48), (0.2, 0.25, 0.3)),
               walls=(0.1, 0.55, 0.6), ground=(0.1, 0.12, 0.15), light=0.35, ambient=0.25),
)
"""Looks kept out of training and of every test's tuning: robustness is measured here."""

FAMILIES: dict[str, tuple[Background, ...]] = {"train": TRAIN_BACKGROUNDS,
                                               "heldout": HELDOUT_BACKGROUNDS}
BACKGROUNDS: dict[str, Background] = {b.name: b for b in (PLAIN, *TRAIN_BACKGROUNDS,
                                                          *HELDOUT_BACKGROUNDS)}


def draw_background(family: str, rng: np.random.Generator) -> Background:
    """One look of ``family`` (``train`` or ``heldout``), uniformly by the episode's rng."""
    if family not in FAMILIES:
        raise ValueError(f"unknown background family {family!r}; choose from "
                         f"{', '.join(FAMILIES)}")
    looks = FAMILIES[family]
    return looks[int(rng.integers(len(looks)))]
