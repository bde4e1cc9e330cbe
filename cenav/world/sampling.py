"""Start–goal sampling: collision-free, at least `min_distance` apart, connected by a path."""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy import ndimage
from torch import Tensor

from cenav.errors import ConfigError
from cenav.world.occupancy import rasterise
from cenav.world.world import World

__all__ = ["SAMPLING_RESOLUTION", "sample_start_goal"]

SAMPLING_RESOLUTION = 0.05  # [m] grid pitch of the connectivity check
# Goal candidates drawn per start and round of rejection sampling.
_CANDIDATES = 64
_ROUNDS = 20


def _world_sampler(world: World, w: int, radius: float, res: float) -> tuple[Tensor, Tensor]:
    """Free cells of world w and their 4-connected component labels: (F, 2) cell centres
    [m] and (F,) long labels. Cells are free when their centre has clearance
    > radius + res / sqrt(2), so every point of the cell is collision-free and two
    4-adjacent free cells are joined by a collision-free segment."""
    occ = rasterise(world, w, res, radius + res / math.sqrt(2))
    labels, _ = ndimage.label(~occ)  # 4-connectivity
    i, j = np.nonzero(labels)
    centres = np.stack([(j + 0.5) * res, (i + 0.5) * res], 1)
    return torch.from_numpy(centres).float(), torch.from_numpy(labels[i, j]).long()


def sample_start_goal(
    world: World,
    world_idx: Tensor,
    radius: float,
    min_distance: float,
    generator: torch.Generator,
    resolution: float = SAMPLING_RESOLUTION,
) -> tuple[Tensor, Tensor]:
    """Draw one start and one goal per env.

    Start: uniform over the free area (a free cell, then uniform within it). Goal: uniform
    over the free cells of the start's connected component at least `min_distance` [m] from
    the start (vectorised rejection sampling, 64 candidates per start and round; a start
    with no valid goal is redrawn). Deterministic for a given generator state.

    Args:
        world_idx: (E,) long worlds; radius: robot radius [m]; min_distance: [m].
    Returns:
        start (E, 2), goal (E, 2) float32 [m], on world's device.
    Raises:
        ConfigError: a world has no free space, or no pair that far apart was found.
    """
    world_idx = world_idx.long().cpu()
    E = world_idx.shape[0]
    start = torch.zeros(E, 2)
    goal = torch.zeros(E, 2)
    for w in torch.unique(world_idx).tolist():  # one grid per distinct world, envs batched
        envs = (world_idx == w).nonzero(as_tuple=True)[0]
        cells, labels = _world_sampler(world, w, radius, resolution)
        if cells.shape[0] == 0:
            raise ConfigError(f"world {w} has no free space for a robot of radius {radius} m")
        pending = envs
        for _ in range(_ROUNDS):  # rejection rounds, each batched over pending envs
            n = pending.shape[0]
            si = torch.randint(0, cells.shape[0], (n,), generator=generator)
            s = cells[si] + (torch.rand(n, 2, generator=generator) - 0.5) * resolution
            gi = torch.randint(0, cells.shape[0], (n, _CANDIDATES), generator=generator)
            g = cells[gi] + (torch.rand(n, _CANDIDATES, 2, generator=generator) - 0.5) * resolution
            ok = (labels[gi] == labels[si][:, None]) & (torch.linalg.vector_norm(g - s[:, None], dim=-1) >= min_distance)
            found = ok.any(1)
            first = ok.to(torch.int8).argmax(1)
            done = pending[found]
            start[done] = s[found]
            goal[done] = g[found, first[found]]
            pending = pending[~found]
            if pending.numel() == 0:
                break
        if pending.numel():
            raise ConfigError(f"world {w}: no start-goal pair {min_distance} m apart with a path between them")
    return start.to(world.device), goal.to(world.device)
