"""Shortest collision-free path lengths (the l_i of SPL, Anderson et al. 2018; paper §4).

The robot disc of radius r is reduced to a point by inflating the boxes by r
(`occupancy.rasterise`); the free cells form a 16-connected graph (moves (1,0), (1,1),
(1,2) and their symmetries, with edge length res * ||move||; a move is allowed only when the
cells its segment crosses are free, so no corner is cut) and Dijkstra gives the length.

Error bound: 16-connected moves approximate any direction within 13.3 deg, so a grid path
is at most 1/cos(13.28 deg) - 1 = 2.75 % longer than the straight segments it replaces;
start and goal are snapped to cell centres (<= res / sqrt(2) each, added back as straight
offsets); obstacle boundaries are resolved to +- res / 2 (cell centres are exact), so a gap
narrower than 2 r + res may be judged open or closed either way; and the path keeps about
one extra cell from each obstacle corner it rounds (measured: ~4 res per rounded corner).
With the default res = 0.05 m:
    L_true - 0.1 m <= L <= 1.0275 L_true + 0.1 m + 0.2 m per rounded corner.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from cenav.errors import ConfigError
from cenav.world.occupancy import rasterise
from cenav.world.world import World

__all__ = ["PATH_RESOLUTION", "free_grid_graph", "grid_distances", "shortest_path_lengths", "snap_to_free"]

PATH_RESOLUTION = 0.05  # [m] grid resolution of the path search
# (di, dj, cells crossed by the segment besides its ends), one per undirected move pair.
_MOVES = (
    (0, 1, ()),
    (1, 0, ()),
    (1, 1, ((0, 1), (1, 0))),
    (1, -1, ((0, -1), (1, 0))),
    (1, 2, ((0, 1), (1, 1))),
    (1, -2, ((0, -1), (1, -1))),
    (2, 1, ((1, 0), (1, 1))),
    (2, -1, ((1, 0), (1, -1))),
)
# Snapping neighbourhood (cells) for a start/goal whose own cell is inflated-occupied.
_SNAP = 2
# First search bound of a pair: factor x its straight distance + margin [m] (`grid_distances`).
_BOUND_FACTOR, _BOUND_MARGIN = 1.15, 0.5


def _shifted(free: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[i, j] = free[i + di, j + dj] (False outside the grid)."""
    H, W = free.shape
    out = np.zeros_like(free)
    i0, i1 = max(0, -di), min(H, H - di)
    j0, j1 = max(0, -dj), min(W, W - dj)
    out[i0:i1, j0:j1] = free[i0 + di : i1 + di, j0 + dj : j1 + dj]
    return out


def free_grid_graph(free: np.ndarray, resolution: float) -> sp.csr_matrix:
    """Undirected 16-connected graph over the cells of a (H, W) free grid: (HW, HW) CSR with
    edge weights res * ||move|| [m], stored in both directions (symmetric), so that a search
    uses it as a directed graph and scipy does not symmetrise it again on every call."""
    H, W = free.shape
    ids = np.arange(H * W).reshape(H, W)
    rows, cols, vals = [], [], []
    for di, dj, crossed in _MOVES:  # 8 move types, each vectorised over the grid
        ok = free & _shifted(free, di, dj)
        for ci, cj in crossed:
            ok &= _shifted(free, ci, cj)
        src = ids[ok]
        dst = src + di * W + dj
        w = np.full(src.shape, resolution * np.hypot(di, dj))
        rows += [src, dst]
        cols += [dst, src]
        vals += [w, w]
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(H * W, H * W)
    )


def grid_distances(graph: sp.csr_matrix, src: np.ndarray, dst: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """Exact graph distance [m] from cell src[k] to cell dst[k] (inf if unreachable): one
    Dijkstra per distinct source cell, stopped at the largest `bound` [m] of its pairs, and
    run again unbounded for the pairs whose goal lay beyond it.

    A search stopped at a bound b settles exactly the cells within b (scipy's `limit`), so a
    finite answer equals the unbounded one, bit for bit; the bound only saves the cells
    beyond b. With b = 1.15 x the straight distance + 0.5 m (the paper suite's paths are at
    most 1.07 x it), regenerating the paper suite takes 57 s instead of 107 s on one core
    (docs/DESIGN.md §5, "Bounded path searches").

    Args:
        graph: (C, C) symmetric CSR from `free_grid_graph`.
        src, dst: (M,) flat cell indices; bound: (M,) search bounds [m].
    Returns:
        (M,) float64 distances [m].
    """
    out = np.empty(len(src))
    uniq, inv = np.unique(src, return_inverse=True)
    for u, cell in enumerate(uniq):  # one C search per source; each settles 10^5-10^6 cells
        sel = np.flatnonzero(inv == u)
        d = dijkstra(graph, directed=True, indices=int(cell), limit=float(bound[sel].max()))[dst[sel]]
        far = ~np.isfinite(d)
        if far.any():
            d[far] = dijkstra(graph, directed=True, indices=int(cell))[dst[sel[far]]]
        out[sel] = d
    return out


def snap_to_free(points: np.ndarray, free: np.ndarray, resolution: float) -> np.ndarray:
    """Flat index of the free cell nearest each point (N, 2) [m] within +-2 cells, -1 if none.
    Cell (i, j) has centre ((j + 0.5) res, (i + 0.5) res)."""
    H, W = free.shape
    off = np.arange(-_SNAP, _SNAP + 1)
    di, dj = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))  # (S,)
    i0 = np.floor(points[:, 1] / resolution).astype(int)
    j0 = np.floor(points[:, 0] / resolution).astype(int)
    ci, cj = i0[:, None] + di, j0[:, None] + dj  # (N, S)
    inside = (ci >= 0) & (ci < H) & (cj >= 0) & (cj < W)
    ok = inside & free[np.clip(ci, 0, H - 1), np.clip(cj, 0, W - 1)]
    d = np.hypot((cj + 0.5) * resolution - points[:, :1], (ci + 0.5) * resolution - points[:, 1:])
    d = np.where(ok, d, np.inf)
    best = d.argmin(1)
    n = np.arange(len(points))
    return np.where(np.isfinite(d[n, best]), ci[n, best] * W + cj[n, best], -1)


def shortest_path_lengths(
    world: World,
    w: int,
    starts: np.ndarray,
    goals: np.ndarray,
    radius: float,
    resolution: float = PATH_RESOLUTION,
) -> np.ndarray:
    """Shortest collision-free path length for a disc of `radius` [m] in world `w`.

    Args:
        starts, goals: (N, 2) [m] (numpy or torch).
        radius: robot radius [m]; resolution: search grid pitch [m] (bound in module doc).
    Returns:
        (N,) float64 lengths [m]; inf where no path exists (or start/goal not free).
    """
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    if starts.shape != goals.shape:
        raise ConfigError(f"starts and goals must have the same shape, got {starts.shape} and {goals.shape}")
    if len(starts) == 0:
        return np.zeros(0)
    free = ~rasterise(world, w, resolution, radius)
    W = free.shape[1]
    s_cell, g_cell = snap_to_free(starts, free, resolution), snap_to_free(goals, free, resolution)
    out = np.full(len(starts), np.inf)
    ok = (s_cell >= 0) & (g_cell >= 0)
    if not ok.any():
        return out
    graph = free_grid_graph(free, resolution)

    def centre(cell: np.ndarray) -> np.ndarray:
        return np.stack([(cell % W + 0.5) * resolution, (cell // W + 0.5) * resolution], 1)

    straight = np.linalg.norm(centre(s_cell[ok]) - centre(g_cell[ok]), axis=1)
    grid_len = grid_distances(graph, s_cell[ok], g_cell[ok], _BOUND_FACTOR * straight + _BOUND_MARGIN)
    extra = np.linalg.norm(starts[ok] - centre(s_cell[ok]), axis=1) + np.linalg.norm(goals[ok] - centre(g_cell[ok]), axis=1)
    same = s_cell[ok] == g_cell[ok]
    length = np.where(same, np.linalg.norm(starts[ok] - goals[ok], axis=1), grid_len + extra)
    out[ok] = length
    return out
