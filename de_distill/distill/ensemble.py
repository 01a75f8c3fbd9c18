"""Several trained executors acting as one (``ensemble:PATH+PATH+...``)."""

from __future__ import annotations

import torch
from torch import nn

from de_distill.distill.modeling_executor import ExecutorPolicy, with_grip

SHARED_SETTINGS = ("representation", "edge_method", "cameras", "image_size", "state_dim",
                   "backend", "grip_sampling", "trained_task")
"""What every member must share: the views are rendered once for all of them, and the grip
is decided (drawn or thresholded) once from their mean."""


def parse_ensemble(target: str) -> tuple[list[str], str]:
    """``PATH+PATH[+...][#backend]`` as the member paths and the backend ("" for each
    member's own). Paths are joined by ``+``, not commas, so that an ensemble can be one
    executor of a ``skills:SKILL=SPEC,...`` policy."""
    paths, _, backend = target.partition("#")
    members = paths.split("+")
    if len(members) < 2 or not all(members):
        raise ValueError(f"ensemble:{target}: an ensemble needs two or more checkpoints and no "
                         "empty path: give ensemble:PATH+PATH[+...]")
    return members, backend


class ExecutorEnsemble(nn.Module):
    """Executors trained alike (other seeds, other data) acting together: the mean of their
    velocities and of their probabilities to close the gripper, the grip drawn (or thresholded)
    from that mean as one member would. Behaves as one policy towards ``StudentTeacher``."""

    def __init__(self, members: list[ExecutorPolicy]) -> None:
        super().__init__()
        if len(members) < 2:
            raise ValueError(f"an ensemble needs two or more checkpoints, got {len(members)}: "
                             "give ensemble:PATH+PATH[+...]")
        first = members[0]
        for other in members[1:]:
            if other.name != first.name:
                raise ValueError(f"an ensemble's members are one kind of policy: {first.name} "
                                 f"and {other.name} are mixed")
            for field in SHARED_SETTINGS:
                a, b = getattr(first.config, field), getattr(other.config, field)
                if a != b:
                    raise ValueError(f"an ensemble's members must agree on {field}: it is "
                                     f"{a!r} in the first and {b!r} in another")
        self.members = nn.ModuleList(members)
        self.config = first.config
        self.name = f"{first.name}_ensemble"
        self._grip_generator = torch.Generator().manual_seed(0)

    @torch.no_grad()
    def predict(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """The members' mean velocities (B, 4) and mean close probability (B,)."""
        velocities, probabilities = zip(*(member.predict(batch) for member in self.members),
                                        strict=True)
        return torch.stack(velocities).mean(0), torch.stack(probabilities).mean(0)

    @torch.no_grad()
    def select_action(self, batch: dict, **kwargs) -> torch.Tensor:
        """The action (B, 5) from the members' means, as ``ExecutorPolicy.select_action``."""
        velocity, close_probability = self.predict(batch)
        return with_grip(velocity, close_probability,
                         self._grip_generator if self.config.grip_sampling else None)

    def reset(self) -> None:
        """Start an episode: re-seed the grip draws and reset the members (their chunks)."""
        self._grip_generator.manual_seed(0)
        for member in self.members:
            member.reset()
