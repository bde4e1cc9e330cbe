"""Plant: the contract between a navigation policy and a robot's low-level controller.

A plant turns a commanded body velocity (vx, vy, vyaw) into the motion the robot actually
achieves over one control step (docs/DESIGN.md §3 "Embodiments"). The interface speaks torch
tensors of shape (num_envs, ...) at its edges only, so a MuJoCo plant that steps a physics
model internally can sit behind it too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch
from torch import Tensor

__all__ = ["Axes", "Plant", "PlantOutput", "VelocityLimits"]


@dataclass(frozen=True)
class Axes:
    """One non-negative number per body-velocity axis (vx, vy, vyaw); units given by the user."""

    vx: float
    vy: float
    vyaw: float

    def as_tensor(self, device: torch.device | str = "cpu") -> Tensor:
        """(3,) float32 tensor (vx, vy, vyaw)."""
        return torch.tensor([self.vx, self.vy, self.vyaw], dtype=torch.float32, device=device)


@dataclass(frozen=True)
class VelocityLimits(Axes):
    """Maximum absolute body velocity command of a robot (symmetric limits).

    Attributes:
        vx: forward/backward speed limit [m/s].
        vy: lateral (strafe) speed limit [m/s].
        vyaw: yaw-rate limit [rad/s].
    """


@dataclass(frozen=True)
class PlantOutput:
    """What the robot did during one control step.

    Attributes:
        velocity: (num_envs, 3) achieved body-frame velocity (vx [m/s], vy [m/s],
            vyaw [rad/s]) averaged over the step; the simulator integrates the pose from it.
        tilt: (num_envs, 2) body roll and pitch at the end of the step [rad].
    """

    velocity: Tensor
    tilt: Tensor


@runtime_checkable
class Plant(Protocol):
    """A batched robot: velocity limits, radius, and a low-level controller model.

    Attributes:
        name: profile name, e.g. "go2".
        limits: command limits; the policy's action space is the box [-limits, limits].
        radius: collision radius of the body's footprint [m].
        num_envs: batch size fixed at construction.
    """

    name: str
    limits: VelocityLimits
    radius: float
    num_envs: int

    def reset(self, mask: Tensor | None = None) -> None:
        """Reset the controller state of the envs where `mask` (num_envs,) bool is true
        (all envs when None): robot at rest, command history cleared."""

    def step(self, command: Tensor, dt: float) -> PlantOutput:
        """Advance one control step of `dt` seconds under `command` (num_envs, 3), given in
        body frame and clipped by the plant to its limits."""
