"""Boundary walls: the four boxes that close a rectangular world."""

from __future__ import annotations

import numpy as np

__all__ = ["WALL_THICKNESS", "boundary_walls"]

WALL_THICKNESS = 0.2  # [m] thickness of boundary walls (placed outside [0, extent])


def boundary_walls(extent_x: float, extent_y: float, thickness: float = WALL_THICKNESS) -> np.ndarray:
    """(4, 5) boxes (cx, cy, hx, hy, yaw) just outside [0, ex] x [0, ey], so the whole
    interior stays free and no ray or robot can leave the world."""
    ex, ey, t = extent_x, extent_y, thickness
    h = t / 2
    return np.array(
        [
            [ex / 2, -h, ex / 2 + t, h, 0.0],  # bottom
            [ex / 2, ey + h, ex / 2 + t, h, 0.0],  # top
            [-h, ey / 2, h, ey / 2 + t, 0.0],  # left
            [ex + h, ey / 2, h, ey / 2 + t, 0.0],  # right
        ],
        dtype=np.float32,
    )
