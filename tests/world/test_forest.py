"""Procedural worlds are deterministic from their seed and follow their parameters."""

from __future__ import annotations

import torch

from cenav.world.corridor import CorridorParams, corridor_world
from cenav.world.forest import ForestParams, obstacle_forest


def test_forest_is_identical_for_the_same_seed_and_differs_for_another() -> None:
    a = obstacle_forest(3, size=20.0, num_obstacles=100, seed=4)
    b = obstacle_forest(3, size=20.0, num_obstacles=100, seed=4)
    c = obstacle_forest(3, size=20.0, num_obstacles=100, seed=5)
    assert torch.equal(a.boxes, b.boxes)
    assert torch.equal(a.index.cell_boxes, b.index.cell_boxes)
    assert not torch.equal(a.boxes, c.boxes)


def test_forest_world_does_not_depend_on_batch_size() -> None:
    one = obstacle_forest(1, size=20.0, num_obstacles=50, seed=9)
    three = obstacle_forest(3, size=20.0, num_obstacles=50, seed=9)
    assert torch.equal(one.boxes[0], three.boxes[0])


def test_forest_boxes_follow_the_design_distribution() -> None:
    w = obstacle_forest(1, size=40.0, num_obstacles=500, seed=0)
    obstacles = w.boxes[0, :500]
    sides = 2 * obstacles[:, 2:4]
    default = ForestParams()
    assert sides.min() >= default.min_side and sides.max() <= default.max_side
    assert obstacles[:, :2].min() >= 0 and obstacles[:, :2].max() <= 40
    assert w.boxes.shape == (1, 504, 5)  # 500 obstacles + 4 walls


def test_corridor_world_is_deterministic_and_closed() -> None:
    a = corridor_world(2, seed=1)
    b = corridor_world(2, seed=1)
    assert torch.equal(a.boxes, b.boxes) and torch.equal(a.valid, b.valid)
    assert not torch.equal(a.boxes[0], corridor_world(1, seed=2).boxes[0][: a.boxes.shape[1]])
    # every ray from the centre is blocked within the world's diagonal: the maze is closed
    size = CorridorParams().size
    scan = a.scan(torch.full((2, 2), size / 2), torch.zeros(2), torch.arange(2), max_range=2 * size)
    assert scan.max() < size * 1.5
