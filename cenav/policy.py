"""Policy: anything that maps a batched navigation observation to velocity commands."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from torch import Tensor

from cenav.sim.observation import Observation

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """A batched navigation policy.

    `act` returns body-velocity commands (num_envs, 3) = (vx [m/s], vy [m/s], vyaw [rad/s]).
    Learned policies read only `obs.scan` and `obs.state` (the paper's observation);
    classical planners (DWA) may also read the privileged fields of `Observation`.

    The evaluation runner calls `act` on `obs.subset(running)`, the envs whose episode is
    still running, so `act` must not keep per-env state between calls (none of the built-in
    policies does; a recurrent policy would key its memory on the env ids it is given).
    """

    def reset(self, mask: Tensor | None = None) -> None:
        """Clear per-env memory where `mask` (num_envs,) bool is true (all when None)."""

    def act(self, obs: Observation) -> Tensor:
        """Commands (num_envs, 3) for the current observation."""
