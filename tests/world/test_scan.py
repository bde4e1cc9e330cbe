"""World.scan is exact: it matches an independent per-ray segment-intersection reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from world_reference import reference_ray_cast

from cenav.world import kernels
from cenav.world.corridor import corridor_world
from cenav.world.forest import V1_FOREST, obstacle_forest
from cenav.world.world import World


def _random_poses(world: World, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    wi = torch.randint(0, world.num_worlds, (n,), generator=g)
    pos = torch.rand(n, 2, generator=g) * world.extent[wi]
    yaw = (torch.rand(n, generator=g) * 2 - 1) * math.pi
    return pos, yaw, wi


def _max_error(
    world: World, n: int, seed: int, num_rays: int = 144, max_range: float = 4.0, margin: float = 0.0
) -> float:
    pos, yaw, wi = _random_poses(world, n, seed)
    pos = pos * (1 + 2 * margin / world.extent[wi]) - margin  # margin [m] beyond every side
    scan = world.scan(pos, yaw, wi, num_rays, max_range).numpy()
    ang = yaw[:, None].double() + torch.arange(num_rays).double() * (2 * math.pi / num_rays)
    d = torch.stack([torch.cos(ang), torch.sin(ang)], -1).numpy()
    err = 0.0
    for w in range(world.num_worlds):  # reference per world
        m = (wi == w).numpy()
        if not m.any():
            continue
        boxes = world.boxes[w][world.valid[w]].numpy()
        o = np.repeat(pos[m].double().numpy(), num_rays, axis=0)
        ref = reference_ray_cast(o, d[m].reshape(-1, 2), boxes, max_range)
        err = max(err, float(np.abs(scan[m].reshape(-1) - ref).max()))
    return err


@pytest.mark.parametrize(
    ("size", "obstacles", "k"),
    [(40.0, 500, None), (20.0, 700, None), (20.0, 700, 4), (20.0, 100, None)],
    ids=["train-forest", "dense-forest", "dense-tiny-lists", "open-forest"],
)
def test_scan_matches_reference_on_random_forests(size: float, obstacles: int, k: int | None) -> None:
    world = obstacle_forest(2, size=size, num_obstacles=obstacles, seed=7, k=k, params=V1_FOREST)
    assert _max_error(world, 48, seed=1) < 1e-4


def test_scan_matches_reference_from_outside_the_index_grid() -> None:
    # origins up to 2 m outside the world (and its grid): the sector certificate does not
    # cover them, so their rays must take the fallback and still be exact
    world = obstacle_forest(2, size=20.0, num_obstacles=700, seed=9, params=V1_FOREST)
    assert _max_error(world, 64, seed=5, margin=2.0) < 1e-4


def test_scan_matches_reference_in_corridor_worlds() -> None:
    world = corridor_world(3, seed=2)
    assert _max_error(world, 48, seed=3) < 1e-4


def test_scan_ray_zero_points_along_heading_and_turns_ccw() -> None:
    # one box 2 m ahead (+x) of a robot at the origin of a big empty world
    boxes = torch.tensor([[[5.0, 5.0, 0.5, 0.5, 0.0], [5.0, 8.0, 0.5, 0.5, 0.0]]])
    world = World(boxes, torch.ones(1, 2, dtype=torch.bool), torch.tensor([[20.0, 20.0]]))
    pos = torch.tensor([[2.5, 5.0]])
    scan = world.scan(pos, torch.zeros(1), torch.zeros(1, dtype=torch.long), num_rays=4)
    assert scan[0, 0].item() == pytest.approx(2.0, abs=1e-5)  # ahead: box face at x = 4.5
    assert scan[0, 1].item() == pytest.approx(4.0)  # left (+y): nothing within range
    # facing +y, ray 3 (body angle 270 deg = right) points to +x
    scan = world.scan(pos, torch.full((1,), math.pi / 2), torch.zeros(1, dtype=torch.long), num_rays=4)
    assert scan[0, 3].item() == pytest.approx(2.0, abs=1e-5)


def test_scan_from_inside_a_box_is_zero() -> None:
    world = obstacle_forest(1, size=10.0, num_obstacles=5, seed=0, params=V1_FOREST)
    centre = world.boxes[0, :1, :2]
    scan = world.scan(centre, torch.zeros(1), torch.zeros(1, dtype=torch.long))
    assert torch.all(scan == 0)


@pytest.mark.slow
def test_compiled_scan_equals_eager_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    world = obstacle_forest(2, size=20.0, num_obstacles=700, seed=5, params=V1_FOREST)
    pos, yaw, wi = _random_poses(world, 1024, seed=4)  # enough flagged rays to compile tier 2
    monkeypatch.setenv("CENAV_COMPILE", "0")
    eager = world.scan(pos, yaw, wi)
    monkeypatch.setenv("CENAV_COMPILE", "1")
    compiled = world.scan(pos, yaw, wi)
    # the main pass and the sector-list pass really ran compiled
    assert {"scan", "rays_indexed"} <= kernels._compiled.keys() and not kernels._compile_failed
    assert torch.allclose(eager, compiled, atol=1e-5)
