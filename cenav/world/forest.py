"""Obstacle forest (paper §4, Fig. wrap-example): an l x l square of N_o random boxes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.walls import WALL_THICKNESS, boundary_walls
from cenav.world.world import World

__all__ = ["FOREST_SIDE_PER_L", "NAVRL_WIDTH_SCALE", "V1_FOREST", "ForestParams", "forest_side", "obstacle_forest"]

# Reading of the paper's forest size l (docs/DESIGN.md §3 "World", calibrated): l is the
# half-extent of the square, as in NavRL's code (map_range = [20, 20] -> a 40 m x 40 m
# terrain), so "l = 20 m" is a 40 m x 40 m forest and "l = 40 m" an 80 m x 80 m one.
FOREST_SIDE_PER_L = 2.0
# Scale on NavRL's obstacle widths U[0.4, 1.1] m, calibrated (docs/DESIGN.md §3 "World").
NAVRL_WIDTH_SCALE = 0.6


def forest_side(l_paper: float) -> float:
    """Side of the square [m] of a forest the paper calls `l_paper` [m] (reading above)."""
    return FOREST_SIDE_PER_L * l_paper


@dataclass(frozen=True)
class ForestParams:
    """Shape of the forest's obstacles (the paper gives no sizes; docs/DESIGN.md §3 "World").

    Side lengths ~ U[min_side, max_side], drawn independently per side. Defaults: NavRL's
    obstacle widths (Isaac Lab HfDiscreteObstaclesTerrainCfg, obstacle_width_range
    U[0.4, 1.1] m) scaled by `NAVRL_WIDTH_SCALE`, the one calibrated parameter of the world
    (docs/DESIGN.md §3 calibration table: with NavRL's own widths the tuned DWA on Go2
    scores far below the paper's DWA row).

    Attributes:
        min_side: smallest box side length [m].
        max_side: largest box side length [m].
        wall_thickness: thickness of the walls closing the square [m].
    """

    min_side: float = round(0.4 * NAVRL_WIDTH_SCALE, 6)  # [m] 0.24: NavRL's 0.4 x scale, docs/DESIGN.md §3
    max_side: float = round(1.1 * NAVRL_WIDTH_SCALE, 6)  # [m] 0.66: NavRL's 1.1 x scale, docs/DESIGN.md §3
    wall_thickness: float = WALL_THICKNESS  # [m]


# Suite v1's obstacles (20 m side read as the whole square): too large for the dense levels
# (docs/DESIGN.md §3: no pair of N_o = 700 passable for a 0.25 m robot).
V1_FOREST = ForestParams(min_side=0.2, max_side=0.6)


def forest_boxes(size: float, num_obstacles: int, rng: np.random.Generator, params: ForestParams) -> np.ndarray:
    """(num_obstacles + 4, 5) boxes of one forest: sides ~ U[min_side, max_side], yaw ~
    U[-pi, pi), centres ~ U[0, size]^2, then the four boundary walls."""
    n = num_obstacles
    centre = rng.uniform(0.0, size, size=(n, 2))
    half = 0.5 * rng.uniform(params.min_side, params.max_side, size=(n, 2))
    yaw = rng.uniform(-np.pi, np.pi, size=(n, 1))
    obstacles = np.concatenate([centre, half, yaw], axis=1).astype(np.float32)
    return np.concatenate([obstacles, boundary_walls(size, size, params.wall_thickness)])


def obstacle_forest(
    num_worlds: int,
    size: float = 40.0,
    num_obstacles: int = 500,
    seed: int = 0,
    params: ForestParams = ForestParams(),
    cell_size: float = 1.0,
    k: int | None = None,
) -> World:
    """W obstacle forests of side `size` [m] with `num_obstacles` boxes each.

    World w is drawn from numpy's PCG64 seeded with (seed, w), so it is bit-identical across
    runs and does not depend on how many worlds are built at once. Training default:
    l = 40 m, N_o = 500; evaluation: l = 20 m, N_o in {100, 300, 500, 700} (paper §4).

    Returns:
        World with boxes (W, num_obstacles + 4, 5), all valid.
    """
    if num_worlds < 1:
        raise ConfigError(f"num_worlds must be >= 1, got {num_worlds}")
    if size <= 0:
        raise ConfigError(f"forest size must be > 0 m, got {size}")
    if num_obstacles < 0:
        raise ConfigError(f"num_obstacles must be >= 0, got {num_obstacles}")
    if not 0 < params.min_side <= params.max_side:
        raise ConfigError("forest sides need 0 < min_side <= max_side")
    boxes = np.stack(
        [forest_boxes(size, num_obstacles, np.random.default_rng([seed, w]), params) for w in range(num_worlds)]
    )
    b = torch.from_numpy(boxes)
    valid = torch.ones(b.shape[:2], dtype=torch.bool)
    extent = torch.full((num_worlds, 2), float(size))
    return World(b, valid, extent, cell_size=cell_size, k=k)
