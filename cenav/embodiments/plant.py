"""Plant: the contract between a navigation policy and a robot's low-level controller.

A plant turns a commanded body velocity (vx, vy, vyaw) into the motion the robot actually
achieves over one control step (docs/DESIGN.md §3 "Embodiments"). The interface speaks torch
tensors of shape (num_envs, ...) at its edges only, so a MuJoCo plant that steps a physics
model internally can sit behind it too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch
from torch import Tensor

from cenav.errors import ConfigError

__all__ = ["AXIS_NAMES", "Axes", "AxisLimit", "Plant", "PlantOutput", "VelocityLimits"]

AXIS_NAMES = ("vx", "vy", "vyaw")
# One axis of a velocity limit as written by a user: a number s >= 0 (the range (-s, s)) or
# a pair (lo, hi) with lo <= 0 <= hi.
AxisLimit = float | Sequence[float]


@dataclass(frozen=True)
class Axes:
    """One non-negative number per body-velocity axis (vx, vy, vyaw); units given by the user."""

    vx: float
    vy: float
    vyaw: float

    def as_tensor(self, device: torch.device | str = "cpu") -> Tensor:
        """(3,) float32 tensor (vx, vy, vyaw)."""
        return torch.tensor([self.vx, self.vy, self.vyaw], dtype=torch.float32, device=device)


def _axis_range(name: str, value: AxisLimit) -> tuple[float, float]:
    """(lo, hi) of one axis from a number s >= 0 (-> (-s, s)) or a pair lo <= 0 <= hi."""
    if isinstance(value, bool):
        raise ConfigError(f"velocity limit {name} must be a number or a (min, max) pair, got {value!r}")
    if isinstance(value, int | float):
        lo, hi = -float(value), float(value)
        if not math.isfinite(hi) or hi < 0:
            raise ConfigError(f"velocity limit {name} must be a finite number >= 0, got {value!r}")
        return (0.0, 0.0) if hi == 0 else (lo, hi)
    pair = tuple(value)
    if len(pair) != 2 or any(isinstance(v, bool) or not isinstance(v, int | float) for v in pair):
        raise ConfigError(f"velocity limit {name} must be a number or a (min, max) pair, got {value!r}")
    lo, hi = float(pair[0]), float(pair[1])
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo <= 0.0 <= hi:
        raise ConfigError(f"velocity limit {name} = {value!r} must satisfy min <= 0 <= max (finite)")
    return (lo + 0.0, hi + 0.0)  # + 0.0 turns -0.0 into 0.0


@dataclass(frozen=True, init=False)
class VelocityLimits:
    """Command range of a robot per body-velocity axis: lower_i <= command_i <= upper_i.

    Built from one value per axis (vx, vy, vyaw): a number s >= 0 is the symmetric range
    (-s, s), the form of every built-in profile; a pair (lo, hi) with lo <= 0 <= hi is an
    asymmetric range, e.g. vx = (-0.5, 1.0) for a base that reverses slower than it drives.
    Zero, (0, 0), marks an axis the robot lacks (vy of a differential-drive base): commands
    on it are clipped to 0 and a plant reports no motion on it. Zero must lie in every range
    (a robot can stop).

    `vx`, `vy`, `vyaw` (and `as_tensor`) give the largest magnitude max(|lo|, hi) per axis,
    the v_max^i of paper Appendix app:scale; `lower`, `upper` (and `bounds`) the range.

    Attributes:
        lower: (vx, vy, vyaw) lower bounds [m/s, m/s, rad/s], each <= 0.
        upper: (vx, vy, vyaw) upper bounds [m/s, m/s, rad/s], each >= 0.
    """

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __init__(self, vx: AxisLimit, vy: AxisLimit, vyaw: AxisLimit) -> None:
        ranges = [_axis_range(n, v) for n, v in zip(AXIS_NAMES, (vx, vy, vyaw), strict=True)]
        object.__setattr__(self, "lower", tuple(r[0] for r in ranges))
        object.__setattr__(self, "upper", tuple(r[1] for r in ranges))

    def __repr__(self) -> str:
        return "VelocityLimits(" + ", ".join(
            f"{n}={v!r}" for n, v in zip(AXIS_NAMES, self.axes(), strict=True)
        ) + ")"

    # -- scalar view (max magnitude), kept for the callers of the symmetric limits ----------
    @property
    def vx(self) -> float:
        """Largest |vx| command [m/s]: max(upper, -lower)."""
        return max(self.upper[0], -self.lower[0])

    @property
    def vy(self) -> float:
        """Largest |vy| command [m/s] (0 for a robot without lateral motion)."""
        return max(self.upper[1], -self.lower[1])

    @property
    def vyaw(self) -> float:
        """Largest |vyaw| command [rad/s]."""
        return max(self.upper[2], -self.lower[2])

    @property
    def forward(self) -> float:
        """Largest forward speed upper_vx [m/s]."""
        return self.upper[0]

    def as_tensor(self, device: torch.device | str = "cpu") -> Tensor:
        """(3,) float32 largest magnitudes (vx, vy, vyaw)."""
        return torch.tensor([self.vx, self.vy, self.vyaw], dtype=torch.float32, device=device)

    # -- range view ------------------------------------------------------------------------
    def range(self, axis: str) -> tuple[float, float]:
        """(lo, hi) of one axis by name ("vx", "vy" or "vyaw")."""
        i = AXIS_NAMES.index(axis)
        return self.lower[i], self.upper[i]

    @property
    def present(self) -> tuple[bool, bool, bool]:
        """Per axis whether the robot can move on it (upper > lower)."""
        lo, hi = self.lower, self.upper
        return (hi[0] > lo[0], hi[1] > lo[1], hi[2] > lo[2])

    @property
    def symmetric(self) -> bool:
        """Whether every axis is a range (-s, s)."""
        return all(-lo == hi for lo, hi in zip(self.lower, self.upper, strict=True))

    def bounds(self, device: torch.device | str = "cpu") -> tuple[Tensor, Tensor]:
        """(lower (3,), upper (3,)) float32 tensors [m/s, m/s, rad/s]."""
        lo = torch.tensor(self.lower, dtype=torch.float32, device=device)
        hi = torch.tensor(self.upper, dtype=torch.float32, device=device)
        return lo, hi

    def clip(self, command: Tensor) -> Tensor:
        """command (..., 3) clipped to [lower, upper] per axis."""
        lo, hi = self.bounds(command.device)
        return torch.maximum(torch.minimum(command, hi.to(command.dtype)), lo.to(command.dtype))

    def axes(self) -> tuple[AxisLimit, AxisLimit, AxisLimit]:
        """The constructor's arguments: s for a symmetric axis, (lo, hi) otherwise;
        `VelocityLimits(*limits.axes()) == limits`."""
        out = [
            hi if -lo == hi else (lo, hi) for lo, hi in zip(self.lower, self.upper, strict=True)
        ]
        return out[0], out[1], out[2]

    def to_document(self) -> dict[str, float | list[float]]:
        """The profile-file form {"vx": s | [lo, hi], "vy": ..., "vyaw": ...}."""
        return {n: v if isinstance(v, float) else list(v)
                for n, v in zip(AXIS_NAMES, self.axes(), strict=True)}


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
        limits: command limits; the policy's action space is the box
            [limits.lower, limits.upper].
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
        body frame and clipped by the plant to [limits.lower, limits.upper]; an axis the
        robot lacks (zero range) has zero achieved velocity."""
