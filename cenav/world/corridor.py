"""Corridor worlds (paper Fig. dwa (a)): a small maze of wall boxes with turns and T-junctions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.walls import boundary_walls
from cenav.world.world import World

__all__ = ["CorridorParams", "corridor_world"]


@dataclass(frozen=True)
class CorridorParams:
    """Maze layout (the paper shows corridors but gives no sizes; our choice, docs/DESIGN.md §3).

    Attributes:
        size: world side [m].
        min_pitch, max_pitch: maze cell pitch [m]; corridor width = pitch - wall_thickness,
            so the defaults give corridors about 1.5–3 m wide. Drawn per world.
        wall_thickness: interior wall thickness [m].
        loop_fraction: fraction of the remaining interior walls removed after carving the
            spanning tree, which opens loops and T-/X-junctions.
    """

    size: float = 20.0  # [m]
    min_pitch: float = 1.7  # [m]
    max_pitch: float = 3.2  # [m]
    wall_thickness: float = 0.2  # [m]
    loop_fraction: float = 0.15


def _maze_walls(n: int, rng: np.random.Generator, loop_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed walls of an n x n maze carved by a randomised depth-first search.

    Returns:
        vertical (n, n - 1) bool: wall between cell (i, j) and (i, j + 1) (row i = y).
        horizontal (n - 1, n) bool: wall between cell (i, j) and (i + 1, j).
    """
    vert = np.ones((n, n - 1), dtype=bool)
    horz = np.ones((n - 1, n), dtype=bool)
    seen = np.zeros((n, n), dtype=bool)
    stack = [(int(rng.integers(n)), int(rng.integers(n)))]
    seen[stack[0]] = True
    while stack:  # maze carving over at most n^2 cells at build time
        i, j = stack[-1]
        nbrs = [(a, b) for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)) if 0 <= a < n and 0 <= b < n and not seen[a, b]]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[int(rng.integers(len(nbrs)))]
        if a == i:
            vert[i, min(j, b)] = False
        else:
            horz[min(i, a), j] = False
        seen[a, b] = True
        stack.append((a, b))
    vert &= rng.random(vert.shape) >= loop_fraction
    horz &= rng.random(horz.shape) >= loop_fraction
    return vert, horz


def corridor_boxes(params: CorridorParams, rng: np.random.Generator) -> np.ndarray:
    """(N, 5) wall boxes of one corridor world, boundary walls included."""
    pitch = rng.uniform(params.min_pitch, params.max_pitch)
    n = max(2, int(params.size // pitch))
    pitch = params.size / n
    vert, horz = _maze_walls(n, rng, params.loop_fraction)
    h = params.wall_thickness / 2
    half_len = pitch / 2 + h
    i, j = np.nonzero(vert)  # wall at x = (j + 1) pitch, spanning row i
    v = np.stack([(j + 1) * pitch, (i + 0.5) * pitch, np.full(i.shape, h), np.full(i.shape, half_len), np.zeros(i.shape)], 1)
    i, j = np.nonzero(horz)  # wall at y = (i + 1) pitch, spanning column j
    hz = np.stack([(j + 0.5) * pitch, (i + 1) * pitch, np.full(i.shape, half_len), np.full(i.shape, h), np.zeros(i.shape)], 1)
    walls = boundary_walls(params.size, params.size, params.wall_thickness)
    return np.concatenate([v, hz, walls]).astype(np.float32)


def corridor_world(
    num_worlds: int,
    seed: int = 0,
    params: CorridorParams = CorridorParams(),
    cell_size: float = 1.0,
    k: int | None = None,
) -> World:
    """W corridor mazes; world w from numpy's PCG64 seeded with (seed, w) (bit-identical
    across runs, independent of num_worlds). Box lists are padded to the longest."""
    if num_worlds < 1:
        raise ConfigError(f"num_worlds must be >= 1, got {num_worlds}")
    if params.size <= 0 or not 0 < params.wall_thickness < params.min_pitch <= params.max_pitch:
        raise ConfigError(f"invalid corridor parameters: {params}")
    per = [corridor_boxes(params, np.random.default_rng([seed, w])) for w in range(num_worlds)]
    B = max(len(b) for b in per)
    boxes = np.zeros((num_worlds, B, 5), dtype=np.float32)
    valid = np.zeros((num_worlds, B), dtype=bool)
    for w, b in enumerate(per):  # over worlds at build time
        boxes[w, : len(b)] = b
        valid[w, : len(b)] = True
    extent = torch.full((num_worlds, 2), float(params.size))
    return World(torch.from_numpy(boxes), torch.from_numpy(valid), extent, cell_size=cell_size, k=k)
