"""Shortest collision-free path lengths on hand-made worlds, and the sampler's guarantees."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cenav.errors import ConfigError
from cenav.world.forest import obstacle_forest
from cenav.world.occupancy import rasterise
from cenav.world.paths import free_grid_graph, grid_distances, shortest_path_lengths
from cenav.world.sampling import sample_start_goal
from cenav.world.walls import boundary_walls
from cenav.world.world import World

BOUND = 1.0275  # 16-connected overestimate, stated in cenav.world.paths


def _world(extra: list[list[float]], size: float = 10.0) -> World:
    boxes = np.concatenate([np.asarray(extra, dtype=np.float32).reshape(-1, 5), boundary_walls(size, size)])
    return World(
        torch.from_numpy(boxes)[None], torch.ones(1, len(boxes), dtype=torch.bool), torch.tensor([[size, size]])
    )


def test_open_world_path_equals_euclidean_within_the_stated_bound() -> None:
    world = _world([[9.5, 9.5, 0.1, 0.1, 0.0]])
    starts = np.array([[1.0, 1.0], [1.0, 5.0], [2.0, 1.0]])
    goals = np.array([[8.0, 8.0], [9.0, 5.0], [8.0, 4.0]])
    length = shortest_path_lengths(world, 0, starts, goals, radius=0.2)
    euclid = np.linalg.norm(goals - starts, axis=1)
    assert np.all(length >= euclid - 0.1)
    assert np.all(length <= BOUND * euclid + 0.1)


def test_wall_with_one_gap_gives_the_detour_length() -> None:
    # a wall at x = 5 from y = 0 to y = 8, leaving a gap y in [8, 10] (robot radius 0.2)
    world = _world([[5.0, 4.0, 0.1, 4.0, 0.0]])
    start, goal = np.array([[3.0, 2.0]]), np.array([[7.0, 2.0]])
    length = shortest_path_lengths(world, 0, start, goal, radius=0.2)[0]
    # taut string: tangent from the start to the inflated corner disc (centre (4.9, 8),
    # r = 0.2), arc over it (heading 74.25 deg -> 0), 0.2 m along the top, and back down
    d = math.hypot(1.9, 6.0)
    heading = math.atan2(6.0, 1.9) + math.asin(0.2 / d)
    detour = 2 * (math.sqrt(d * d - 0.04) + 0.2 * heading) + 0.2  # 13.30 m
    assert detour - 0.1 <= length <= BOUND * detour + 0.1 + 2 * 0.2  # two rounded corners


def test_blocked_goal_has_infinite_path_length() -> None:
    world = _world([[5.0, 5.0, 0.1, 5.5, 0.0]])  # a wall cutting the world in two
    length = shortest_path_lengths(world, 0, np.array([[2.0, 5.0], [2.0, 5.0]]), np.array([[8.0, 5.0], [2.0, 8.0]]), 0.2)
    assert math.isinf(length[0]) and length[1] == pytest.approx(3.0, abs=0.1)


def test_bounded_searches_equal_full_dijkstra_bit_for_bit_including_pairs_beyond_the_bound() -> None:
    from scipy.sparse.csgraph import dijkstra

    world = obstacle_forest(1, 12.0, 60, seed=5)
    free = ~rasterise(world, 0, 0.1, 0.25)
    graph = free_grid_graph(free, 0.1)
    assert (graph != graph.T).nnz == 0  # stored in both directions
    cells = np.flatnonzero(free.ravel())
    rng = np.random.default_rng(0)
    src = np.concatenate([rng.choice(cells, 12), np.repeat(cells[:1], 4)])  # 4 pairs share a source
    dst = rng.choice(cells, len(src))
    full = dijkstra(graph, directed=True, indices=src)[np.arange(len(src)), dst]
    for bound in (np.zeros(len(src)), np.full(len(src), 3.0), np.full(len(src), np.inf)):  # 0: all re-run
        np.testing.assert_array_equal(grid_distances(graph, src, dst, bound), full)


def test_sampler_gives_free_connected_distant_pairs_deterministically() -> None:
    world = _world([[5.0, 4.0, 0.1, 4.0, 0.0], [2.0, 7.0, 0.5, 0.5, 0.3]])
    wi = torch.zeros(32, dtype=torch.long)
    s1, g1 = sample_start_goal(world, wi, 0.2, 6.0, torch.Generator().manual_seed(3))
    s2, g2 = sample_start_goal(world, wi, 0.2, 6.0, torch.Generator().manual_seed(3))
    assert torch.equal(s1, s2) and torch.equal(g1, g2)
    assert torch.all(torch.linalg.vector_norm(g1 - s1, dim=1) >= 6.0)
    assert not world.collides(s1, 0.2, wi).any() and not world.collides(g1, 0.2, wi).any()
    length = shortest_path_lengths(world, 0, s1.numpy(), g1.numpy(), 0.2)
    assert np.all(np.isfinite(length))


def test_sampler_rejects_impossible_distances() -> None:
    world = _world([[9.5, 9.5, 0.1, 0.1, 0.0]], size=4.0)
    with pytest.raises(ConfigError, match="no start-goal pair"):
        sample_start_goal(world, torch.zeros(2, dtype=torch.long), 0.2, 10.0, torch.Generator().manual_seed(0))
