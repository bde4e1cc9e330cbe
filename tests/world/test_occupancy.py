"""rasterise: a cell is occupied iff the clearance of its centre is <= inflate, cell for cell
equal to the definition evaluated through World.clearance on every cell centre."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cenav.errors import ConfigError
from cenav.world.occupancy import grid_shape, rasterise
from cenav.world.world import World


def _by_definition(world: World, w: int, res: float, inflate: float) -> np.ndarray:
    """(H, W) bool: World.clearance of every cell centre <= inflate (the slow, direct way)."""
    H, W = grid_shape(world, w, res)
    ii, jj = torch.meshgrid(torch.arange(H), torch.arange(W), indexing="ij")
    pts = torch.stack([(jj + 0.5) * res, (ii + 0.5) * res], -1).float().reshape(H, W, 2)  # one row per grid row
    c = world.clearance(pts, torch.full((H,), w, dtype=torch.long), cap=inflate + 1.0)
    return (c <= inflate).numpy()


def _random_world(seed: int) -> World:
    """Rotated boxes of mixed sizes, some outside the extent, some rows invalid, two worlds of
    extents that are not multiples of the patch size."""
    rng = np.random.default_rng(seed)
    B = 80
    boxes = np.zeros((2, B, 5), np.float32)
    boxes[..., 0] = rng.uniform(-1.0, 9.0, (2, B))
    boxes[..., 1] = rng.uniform(-1.0, 7.0, (2, B))
    boxes[..., 2:4] = rng.uniform(0.0, 0.5, (2, B, 2))
    boxes[..., 4] = rng.uniform(-math.pi, math.pi, (2, B))
    boxes[0, 0] = (4.0, 3.0, 4.5, 0.05, 0.0)  # a wall longer than many patches
    valid = torch.from_numpy(rng.random((2, B)) < 0.8)
    valid[0, 0] = True
    return World(torch.from_numpy(boxes), valid, torch.tensor([[8.0, 6.0], [7.3, 5.55]]))


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize(("res", "inflate"), [(0.05, 0.35), (0.05, 0.25 + 0.05 / math.sqrt(2)), (0.1, 0.0),
                                              (0.037, 0.5)])
def test_rasterise_equals_the_clearance_definition_cell_for_cell(seed: int, res: float, inflate: float) -> None:
    world = _random_world(seed)
    for w in range(world.num_worlds):
        got = rasterise(world, w, res, inflate)
        want = _by_definition(world, w, res, inflate)
        assert got.shape == want.shape == grid_shape(world, w, res)
        assert 0 < want.sum() < want.size
        np.testing.assert_array_equal(got, want)


def test_one_axis_aligned_box_occupies_the_cells_within_inflate_of_it() -> None:
    # box [1.0, 2.0] x [1.0, 1.5] in a 3 m x 3 m world, grid 0.1 m, inflate 0.2 m: a cell is
    # occupied when its centre lies in the box grown by 0.2 m with rounded corners.
    box = torch.tensor([[[1.5, 1.25, 0.5, 0.25, 0.0]]])
    world = World(box, torch.ones(1, 1, dtype=torch.bool), torch.tensor([[3.0, 3.0]]))
    occ = rasterise(world, 0, 0.1, 0.2)
    assert occ.shape == (30, 30)
    cx, cy = np.meshgrid((np.arange(30) + 0.5) * 0.1, (np.arange(30) + 0.5) * 0.1)
    qx = np.clip(np.abs(cx - 1.5) - 0.5, 0, None)
    qy = np.clip(np.abs(cy - 1.25) - 0.25, 0, None)
    np.testing.assert_array_equal(occ, np.hypot(qx, qy) <= 0.2 + 1e-9)
    # columns 8..21 (centres 0.85..2.15 m) along the box's middle row, none beyond
    assert np.flatnonzero(occ[12]).tolist() == list(range(8, 22))


def test_a_world_whose_rows_are_all_invalid_is_free_and_bad_parameters_are_refused() -> None:
    box = torch.tensor([[[1.0, 1.0, 0.5, 0.5, 0.0]]])
    world = World(box, torch.zeros(1, 1, dtype=torch.bool), torch.tensor([[2.0, 2.0]]))
    assert not rasterise(world, 0, 0.1, 0.3).any()
    with pytest.raises(ConfigError, match="resolution"):
        rasterise(world, 0, 0.0)
    with pytest.raises(ConfigError, match="inflate"):
        rasterise(world, 0, 0.1, -0.1)
