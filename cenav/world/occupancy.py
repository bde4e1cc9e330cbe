"""Rasterising a box world into an (inflated) occupancy grid."""

from __future__ import annotations

import math

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.kernels import eager_only
from cenav.world.world import World

__all__ = ["grid_shape", "rasterise"]

# Grid cells per side of a query tile: each tile is one batch row of World.clearance, so
# its points share one spatial-index cell list.
_TILE = 8


def grid_shape(world: World, w: int, resolution: float) -> tuple[int, int]:
    """(H, W) cells covering world w's extent at `resolution` [m/cell]."""
    ex, ey = (float(v) for v in world.extent[w])
    return max(1, math.ceil(ey / resolution - 1e-6)), max(1, math.ceil(ex / resolution - 1e-6))


def rasterise(world: World, w: int, resolution: float, inflate: float = 0.0) -> np.ndarray:
    """Occupancy grid of world `w`, obstacles inflated by `inflate` [m] (e.g. the robot radius).

    Cell (i, j) has its centre at ((j + 0.5) res, (i + 0.5) res) — row i is the y index
    (y up, unlike the image convention of `load_world`). It is occupied when the exact
    clearance of its centre is <= inflate, i.e. a disc of radius `inflate` centred there
    would touch a box. Cells are exact at their centres; boundaries between free and
    occupied are resolved to +- res / 2.

    Returns:
        (H, W) bool array, True = occupied.
    """
    if resolution <= 0:
        raise ConfigError(f"resolution must be > 0, got {resolution}")
    if inflate < 0:
        raise ConfigError(f"inflate must be >= 0, got {inflate}")
    H, W = grid_shape(world, w, resolution)
    Ht, Wt = math.ceil(H / _TILE) * _TILE, math.ceil(W / _TILE) * _TILE
    ii, jj = torch.meshgrid(torch.arange(Ht), torch.arange(Wt), indexing="ij")
    pts = torch.stack([(jj + 0.5) * resolution, (ii + 0.5) * resolution], -1).float().to(world.device)
    # (Ht, Wt, 2) -> tiles (nt, TILE * TILE, 2)
    tiles = pts.reshape(Ht // _TILE, _TILE, Wt // _TILE, _TILE, 2).permute(0, 2, 1, 3, 4).reshape(-1, _TILE * _TILE, 2)
    widx = torch.full((tiles.shape[0],), w, dtype=torch.long, device=world.device)
    with eager_only():  # a one-off query: not worth a compile
        c = world.clearance(tiles, widx, cap=inflate + 1.0)
    c = c.reshape(Ht // _TILE, Wt // _TILE, _TILE, _TILE).permute(0, 2, 1, 3).reshape(Ht, Wt)
    return (c[:H, :W] <= inflate).cpu().numpy()
