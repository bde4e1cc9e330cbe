"""Rasterising a box world into an (inflated) occupancy grid."""

from __future__ import annotations

import math

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.geometry import point_box_distance
from cenav.world.world import World

__all__ = ["grid_shape", "rasterise"]

# Side of the square patches (cells) that cover each box's inflated bounding box; each patch
# is one batch row of the exact distance test.
_PATCH = 8
# Patches tested at once (x _PATCH**2 distance evaluations) [-]: bounds the memory.
_PATCH_CHUNK = 16_384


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

    Box-centred: only the cells within a box's inflated bounding box can be occupied by it,
    half-extents e_x = |cos| hx + |sin| hy + inflate and e_y = |sin| hx + |cos| hy + inflate
    (plus one cell against rounding). Those cells are covered by _PATCH x _PATCH patches,
    each tested exactly with `point_box_distance` <= inflate, and the hits are scattered into
    the grid: the work is the boxes' area, not cells x listed boxes.

    Returns:
        (H, W) bool array, True = occupied.
    """
    if resolution <= 0:
        raise ConfigError(f"resolution must be > 0, got {resolution}")
    if inflate < 0:
        raise ConfigError(f"inflate must be >= 0, got {inflate}")
    H, W = grid_shape(world, w, resolution)
    dev = world.device
    packed = world.index.packed[w, :-1][world.valid[w].to(dev)]  # (N, 6) real boxes
    grid = torch.zeros(H * W, dtype=torch.bool, device=dev)
    if packed.shape[0] == 0:
        return grid.reshape(H, W).cpu().numpy()
    cx, cy, c, s, hx, hy = packed.unbind(-1)
    ex = c.abs() * hx + s.abs() * hy + inflate  # inflated bounding box half-extents [m]
    ey = s.abs() * hx + c.abs() * hy + inflate
    # cells whose centre (j + 0.5) res lies in [cx - ex, cx + ex], widened by one cell
    j0 = torch.floor((cx - ex) / resolution - 0.5).long() - 1
    j1 = torch.ceil((cx + ex) / resolution - 0.5).long() + 1
    i0 = torch.floor((cy - ey) / resolution - 0.5).long() - 1
    i1 = torch.ceil((cy + ey) / resolution - 0.5).long() + 1
    j0, i0 = j0.clamp(0, W - 1), i0.clamp(0, H - 1)
    j1, i1 = j1.clamp(-1, W - 1), i1.clamp(-1, H - 1)
    pw = torch.div(j1 - j0 + _PATCH, _PATCH, rounding_mode="floor").clamp_min(0)  # patches along x
    ph = torch.div(i1 - i0 + _PATCH, _PATCH, rounding_mode="floor").clamp_min(0)
    npatch = pw * ph  # (N,)
    box = torch.repeat_interleave(torch.arange(packed.shape[0], device=dev), npatch)  # (P,) box of patch
    first = torch.cumsum(npatch, 0) - npatch
    k = torch.arange(box.shape[0], device=dev) - first[box]  # patch number within its box
    pi0 = i0[box] + torch.div(k, pw[box], rounding_mode="floor") * _PATCH  # (P,) patch corner cell
    pj0 = j0[box] + torch.remainder(k, pw[box]) * _PATCH
    off = torch.arange(_PATCH, device=dev)
    for a in range(0, box.shape[0], _PATCH_CHUNK):  # memory chunks of patches
        b = slice(a, a + _PATCH_CHUNK)
        ii = (pi0[b, None, None] + off[None, :, None]).expand(-1, _PATCH, _PATCH)  # (p, T, T)
        jj = (pj0[b, None, None] + off[None, None, :]).expand(-1, _PATCH, _PATCH)
        inside = (ii <= i1[box[b], None, None]) & (jj <= j1[box[b], None, None])
        d = point_box_distance((jj + 0.5) * resolution, (ii + 0.5) * resolution, packed[box[b], None, None])
        hit = inside & (d <= inflate)
        grid[(ii * W + jj)[hit]] = True
    return grid.reshape(H, W).cpu().numpy()
