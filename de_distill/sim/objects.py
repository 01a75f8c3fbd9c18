"""RGB-stacking object sets and the official RGB-object meshes.

The meshes ship inside the PyPI package ``dm-robotics-manipulation`` (installed with
``--no-deps`` so that its pins leave mujoco and dm_control alone).
"""

from __future__ import annotations

import functools
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

COLOURS: tuple[str, ...] = ("red", "green", "blue")
"""The three task colours, in the benchmark's order."""
EXTRA_PROP = "magenta"
"""Name (and colour) of the fourth object of the ``four-objects`` condition."""
PROP_NAMES: tuple[str, ...] = (*COLOURS, EXTRA_PROP)
"""Every prop name a task may refer to."""

RGBA: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.1, 0.1, 1.0),
    "green": (0.1, 0.7, 0.15, 1.0),
    "blue": (0.1, 0.2, 0.85, 1.0),
    "yellow": (0.9, 0.8, 0.1, 1.0),
    "magenta": (0.8, 0.1, 0.8, 1.0),
}
"""Display colours of the objects (the three task colours and two distractor colours)."""

TEST_TRIPLETS: dict[str, tuple[str, str, str]] = {
    "cubes": ("s0", "s0", "s0"),
    "set1": ("r3", "s0", "b2"),
    "set2": ("r5", "g2", "b3"),
    "set3": ("r6", "g3", "b5"),
    "set4": ("s0", "g5", "b6"),
    "set5": ("r2", "g6", "s0"),
}
"""Fixed object sets as (red, green, blue) object ids."""

RANDOM_SETS: dict[str, str] = {"train": "train", "heldout": "heldout"}
"""Sets that draw each colour's object per episode from an official mesh directory."""

OBJECT_SETS: tuple[str, ...] = (*TEST_TRIPLETS, *RANDOM_SETS)
"""Every object-set name the simulator accepts (and ``POOL:AXES``, see :func:`shape_pool`)."""
SHAPE_AXES: dict[str, str] = {"2": "sides", "3": "taper", "5": "shear", "6": "height",
                              "7": "width", "8": "depth"}
"""The deformation axes of the RGB-object family by the digit an object's id carries for each
(``e23``: seed shape ``e`` deformed along axes 2 and 3; ``e5``: along 5 only), named by the
parameter each mainly changes in the held-out single-axis objects."""
SHAPE_PARAMETERS: tuple[str, ...] = ("sds", "shr", "drf", "hlw", "shx", "shy", "scx", "scy",
                                     "scz")
"""An object's shape parameters as its mesh file names them: sides, shrink (taper), draft,
hollow, shear x and y, scale x, y and z (percent)."""

MESH_PACKAGE = "dm-robotics-manipulation==0.10.0"
_MESH_MODULE = "dm_robotics.manipulation.props.rgb_objects"
_MESH_SUBDIR = Path("assets/rgb_v1.3/meshes")


class MissingMeshesError(RuntimeError):
    """The official RGB-object meshes are not installed."""


@dataclass(frozen=True)
class ObjectSpec:
    """One RGB object: its official id and the STL file it is built from."""

    object_id: str
    """Official id, e.g. ``"r3"`` or ``"s0"``."""
    mesh_path: Path
    """Absolute path of the STL mesh (metres)."""


@functools.cache
def mesh_root() -> Path:
    """Directory holding ``test_triplets/``, ``train/`` and ``heldout/`` STL meshes."""
    try:
        spec = importlib.util.find_spec(_MESH_MODULE)
    except ModuleNotFoundError:
        spec = None
    if spec is None or not spec.submodule_search_locations:
        raise MissingMeshesError(
            "RGB-object meshes not found: install them with "
            f"`pip install --no-deps {MESH_PACKAGE}`"
        )
    root = Path(next(iter(spec.submodule_search_locations))) / _MESH_SUBDIR
    if not (root / "test_triplets").is_dir():
        raise MissingMeshesError(
            f"RGB-object meshes missing under {root}: reinstall with "
            f"`pip install --no-deps --force-reinstall {MESH_PACKAGE}`"
        )
    return root


@functools.cache
def _mesh_index(subdir: str) -> dict[str, Path]:
    return {p.name.split("_", 1)[0]: p for p in sorted((mesh_root() / subdir).glob("*.stl"))}


def object_spec(object_id: str) -> ObjectSpec:
    """The spec of one object id, looked up in every official mesh directory."""
    for subdir in ("test_triplets", "train", "heldout"):
        path = _mesh_index(subdir).get(object_id)
        if path is not None:
            return ObjectSpec(object_id, path)
    raise ValueError(f"unknown RGB object id {object_id!r}; ids look like 's0', 'r3', 'e23'")


def shape_parameters(object_id: str) -> dict[str, int]:
    """The shape parameters (``SHAPE_PARAMETERS``) of an object, read from its mesh's name."""
    values = dict(re.findall(r"([a-z]+)(\d+)", object_spec(object_id).mesh_path.stem.split(
        "_", 1)[1]))
    return {key: int(values[key]) for key in SHAPE_PARAMETERS}


def shape_pool(name: str) -> tuple[str, ...]:
    """The object ids an object set draws from: ``train``, ``heldout``, or ``POOL:AXES`` — the
    objects of that pool deformed along any of the axis digits (``train:3``: every training
    object with a taper; ``heldout:56``: the held-out ones sheared or scaled)."""
    pool, _, axes = name.partition(":")
    if pool not in RANDOM_SETS:
        raise ValueError(f"unknown object set {name!r}; choose from {', '.join(OBJECT_SETS)} "
                         f"or POOL:AXES with POOL in {', '.join(RANDOM_SETS)}")
    ids = sorted(_mesh_index(RANDOM_SETS[pool]))
    if not axes:
        return tuple(ids)
    unknown = sorted(set(axes) - set(SHAPE_AXES))
    if unknown:
        raise ValueError(f"object set {name!r}: unknown shape axes {', '.join(unknown)}; axes "
                         + ", ".join(f"{k} ({v})" for k, v in SHAPE_AXES.items()))
    chosen = tuple(i for i in ids if set(re.sub(r"^[a-z]+", "", i)) & set(axes))
    if len(chosen) < len(COLOURS):
        raise ValueError(f"object set {name!r} holds {len(chosen)} objects; an episode needs "
                         f"{len(COLOURS)} different ones")
    return chosen


def check_object_set(name: str) -> str:
    """Return ``name`` if it is a known object set, else raise naming the valid ones."""
    if name not in OBJECT_SETS:
        if ":" not in name:
            raise ValueError(f"unknown object set {name!r}; choose from "
                             f"{', '.join(OBJECT_SETS)} or POOL:AXES (e.g. train:3)")
        shape_pool(name)
    return name


def draw_objects(set_name: str, rng: np.random.Generator) -> dict[str, ObjectSpec]:
    """Objects of one episode by colour: fixed for test sets, drawn with ``rng`` otherwise."""
    check_object_set(set_name)
    if set_name in TEST_TRIPLETS:
        ids = TEST_TRIPLETS[set_name]
    else:
        ids = tuple(rng.choice(shape_pool(set_name), size=len(COLOURS), replace=False))
    return {colour: object_spec(str(i)) for colour, i in zip(COLOURS, ids, strict=True)}
