"""Observation: what a navigation policy sees at one control step (paper §3.3.1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from torch import Tensor

if TYPE_CHECKING:
    from cenav.world.world import World

__all__ = ["NUM_RAYS", "SCAN_RANGE", "STATE_DIM", "Observation"]

NUM_RAYS = 144  # rays over 360 deg, paper §3.3.2
SCAN_RANGE = 4.0  # [m] LiDAR max range, paper §3.3.2
STATE_DIM = 7  # goal direction (3) + linear velocity (2) + yaw rate (1) + goal distance (1)


@dataclass(frozen=True)
class Observation:
    """Batched observation.

    Attributes:
        scan: (num_envs, 144) ray distances [m], clipped to 4 m; ray i points at body angle
            2*pi*i/144 (ray 0 straight ahead, counter-clockwise).
        state: (num_envs, 7) body-frame robot state: unit goal direction (gx, gy, 0) (3),
            achieved linear velocity (vx, vy) [m/s] (2), yaw rate [rad/s] (1), goal
            distance [m] (1).
        pose: (num_envs, 3) privileged world-frame pose (x [m], y [m], yaw [rad]).
        goal: (num_envs, 2) privileged world-frame goal (x, y) [m].
        velocity: (num_envs, 3) achieved body velocity (vx, vy, vyaw), same as in `state`.
        world: the batched geometry (privileged; for classical planners such as DWA).
        world_idx: (num_envs,) long, which world of `world` each env lives in.
    """

    scan: Tensor
    state: Tensor
    pose: Tensor
    goal: Tensor
    velocity: Tensor
    world: World
    world_idx: Tensor

    @property
    def num_envs(self) -> int:
        """E, the batch size."""
        return int(self.scan.shape[0])

    def subset(self, mask: Tensor) -> Observation:
        """The observation of the envs where `mask` (E,) bool is true (same world batch)."""
        return Observation(
            scan=self.scan[mask],
            state=self.state[mask],
            pose=self.pose[mask],
            goal=self.goal[mask],
            velocity=self.velocity[mask],
            world=self.world,
            world_idx=self.world_idx[mask],
        )
