"""IdealPlant: a perfect velocity tracker, the circular agent of stage 1 (paper §3.3.1)."""

from __future__ import annotations

import torch
from torch import Tensor

from cenav.embodiments.plant import PlantOutput, VelocityLimits

__all__ = ["DWA_LIMITS", "IdealPlant"]

# General dynamic constraints of the expert (Table tab:dwa_params): |v| <= 1.5 m/s,
# |vyaw| <= 1.57 rad/s.
DWA_LIMITS = VelocityLimits(vx=1.5, vy=1.5, vyaw=1.57)


class IdealPlant:
    """Achieved velocity = command clipped to the limits' range per axis; no lag, no tilt.

    Args:
        num_envs: batch size.
        limits: command limits (defaults to the expert's general constraints).
        radius: collision radius [m] (Table tab:dwa_params: 0.2 m).
        device: torch device of the returned tensors.
    """

    name = "ideal"

    def __init__(
        self,
        num_envs: int,
        limits: VelocityLimits = DWA_LIMITS,
        radius: float = 0.2,
        device: torch.device | str = "cpu",
    ) -> None:
        self.num_envs = num_envs
        self.limits = limits
        self.radius = radius
        self._lo, self._hi = limits.bounds(device)
        self._tilt = torch.zeros(num_envs, 2, device=device)

    def reset(self, mask: Tensor | None = None) -> None:
        """Nothing to reset: the ideal plant has no internal state."""

    def step(self, command: Tensor, dt: float) -> PlantOutput:
        """Achieved velocity (num_envs, 3) = clip(command, limits.lower, limits.upper)."""
        velocity = torch.maximum(torch.minimum(command, self._hi), self._lo)
        return PlantOutput(velocity=velocity, tilt=self._tilt)
