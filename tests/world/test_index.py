"""The spatial index's certificates hold: no box left out of a list can be hit (or be closer)
before the certified distance. These are the claims that make `World.scan` exact."""

from __future__ import annotations

import math

import pytest
import torch

from cenav.world.forest import obstacle_forest
from cenav.world.geometry import ray_box_distance
from cenav.world.index import build_index


def _rays_in_world(size: float, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    pos = torch.rand(n, 2, generator=g) * size
    ang = (torch.rand(n, generator=g) * 2 - 1) * math.pi
    return pos[:, 0], pos[:, 1], torch.cos(ang), torch.sin(ang)


@pytest.mark.parametrize(
    ("size", "obstacles", "k", "k_sector", "certified"),
    [
        (20.0, 700, None, None, 0.99),
        (20.0, 700, None, 8, 0.5),
        (20.0, 700, 4, 64, 0.3),  # K_s capped at the 2K = 8 candidates
        (40.0, 500, None, None, 0.97),
    ],
    ids=["dense", "dense-short-lists", "dense-few-candidates", "train-forest"],
)
def test_sector_certificate_bounds_every_unlisted_box(
    size: float, obstacles: int, k: int | None, k_sector: int | None, certified: float
) -> None:
    world = obstacle_forest(1, size=size, num_obstacles=obstacles, seed=3)
    ind = build_index(world.boxes, world.valid, world.extent, k=k, k_sector=k_sector)
    if k is not None:
        assert ind.k_sector == 2 * k
    x, y, dx, dy = _rays_in_world(size, 3000, seed=4)
    cell = ind.cell_of(x, y)
    ccx, ccy = ind.cell_centre(cell)
    off = torch.hypot(x - ccx, y - ccy)
    S = ind.sectors
    sec = (torch.remainder(torch.atan2(dy, dx), 2 * math.pi) * (S / (2 * math.pi))).floor().long().clamp(0, S - 1)
    B = world.boxes.shape[1]
    # hit distance of every ray against every single box, unclipped (inf for a miss)
    t = ray_box_distance(x[:, None], y[:, None], dx[:, None], dy[:, None], ind.packed[0, None, :B], 1e9)
    t = torch.where(t >= 1e9, torch.full_like(t, math.inf), t)
    listed = torch.zeros(x.shape[0], B + 1, dtype=torch.bool)
    listed.scatter_(1, ind.sector_boxes[0, cell, sec].long(), True)
    unlisted_first = torch.where(listed[:, :B], torch.full_like(t, math.inf), t).amin(1)
    bound = ind.sector_cert[0, cell, sec] - off
    assert bool((unlisted_first >= bound).all())
    # the certificate is not vacuous: most rays' true 4 m scan value lies within it
    assert float((t.amin(1).clamp(max=4.0) <= bound).float().mean()) > certified


def test_sector_lists_hold_the_nearest_reachable_boxes_first() -> None:
    world = obstacle_forest(1, size=20.0, num_obstacles=300, seed=1)
    ind = world.index
    lists = ind.sector_boxes[0].long()  # (G, S, K_s)
    packed = ind.packed[0]
    G = lists.shape[0]
    ccx, ccy = ind.cell_centre(torch.arange(G))
    from cenav.world.geometry import point_box_distance

    d = point_box_distance(ccx[:, None, None], ccy[:, None, None], packed[lists])  # (G, S, K_s)
    real = lists < world.boxes.shape[1]
    d = torch.where(real, d, torch.full_like(d, math.inf))
    assert bool((d[..., 1:] >= d[..., :-1]).all())  # ascending, padding last
    assert bool((d[real] <= ind.sector_cert[0][:, :, None].expand_as(d)[real] + 1e-3).all())


def test_build_refuses_a_sector_count_that_is_not_a_power_of_two() -> None:
    world = obstacle_forest(1, size=10.0, num_obstacles=10, seed=0)
    with pytest.raises(ValueError, match="power of two"):
        build_index(world.boxes, world.valid, world.extent, sectors=12)
