"""Expert: the protocol shared by the stage-1 experts (VelFlow, regression, diffusion)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch
from torch import Tensor

from cenav.embodiments.ideal import DWA_LIMITS

__all__ = ["EXPERT_KINDS", "Expert", "ExpertBatch", "action_scale"]

EXPERT_KINDS = ("velflow", "regression", "diffusion")


def action_scale(device: torch.device | str = "cpu") -> Tensor:
    """(3,) expert limits (1.5 m/s, 1.5 m/s, 1.57 rad/s), Table tab:dwa_params.

    Every expert models the normalised action u = x / action_scale, u in [-1, 1]^3.
    """
    return DWA_LIMITS.as_tensor(device)


@dataclass(frozen=True)
class ExpertBatch:
    """A mini-batch of expert state-action pairs.

    Attributes:
        scan: (B, 144) ray distances [m] (float16 on disk, any float dtype here).
        state: (B, 7) body-frame state (see `cenav.sim.observation.Observation`).
        action: (B, 3) expert command (vx [m/s], vy [m/s], vyaw [rad/s]).
    """

    scan: Tensor
    state: Tensor
    action: Tensor

    def to(self, device: torch.device | str) -> ExpertBatch:
        """The same batch on `device`, as float32."""
        return ExpertBatch(
            self.scan.to(device, torch.float32),
            self.state.to(device, torch.float32),
            self.action.to(device, torch.float32),
        )


@runtime_checkable
class Expert(Protocol):
    """A stage-1 expert (paper §3.3): maps an observation to reference velocities.

    Attributes:
        kind: "velflow", "regression" or "diffusion".
    """

    kind: str

    def sample(self, scan: Tensor, state: Tensor, n: int = 1) -> Tensor:
        """Commands (E, n, 3) in physical units (m/s, m/s, rad/s), within the DWA limits,
        for scan (E, 144) [m] and state (E, 7)."""

    def loss(self, batch: ExpertBatch) -> Tensor:
        """Scalar training loss on `batch` (NLL, MSE or denoising loss)."""
