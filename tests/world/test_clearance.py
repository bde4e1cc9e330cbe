"""World.clearance and World.collides are exact (brute force, and cases worked by hand)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from world_reference import reference_clearance

from cenav.world.forest import obstacle_forest
from cenav.world.world import World


@pytest.mark.parametrize(("size", "obstacles", "k"), [(40.0, 500, None), (20.0, 700, None), (20.0, 700, 4)])
def test_clearance_matches_brute_force_on_random_forests(size: float, obstacles: int, k: int | None) -> None:
    world = obstacle_forest(2, size=size, num_obstacles=obstacles, seed=11, k=k)
    g = torch.Generator().manual_seed(0)
    E, P, cap = 64, 30, 2.0
    wi = torch.randint(0, 2, (E,), generator=g)
    centre = torch.rand(E, 1, 2, generator=g) * size
    points = centre + (torch.rand(E, P, 2, generator=g) - 0.5) * 3.0  # a DWA-like spread
    c = world.clearance(points, wi, cap=cap).numpy()
    for w in range(2):  # reference per world
        m = (wi == w).numpy()
        boxes = world.boxes[w][world.valid[w]].numpy()
        ref = np.minimum(reference_clearance(points[m].reshape(-1, 2).double().numpy(), boxes), cap)
        assert np.abs(c[m].reshape(-1) - ref).max() < 1e-4


def _one_box(yaw: float = 0.0) -> World:
    boxes = torch.tensor([[[5.0, 5.0, 1.0, 0.5, yaw]]])
    return World(boxes, torch.ones(1, 1, dtype=torch.bool), torch.tensor([[10.0, 10.0]]))


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        (6.15, 5.0, True),  # 0.15 m from the right face
        (6.25, 5.0, False),  # 0.25 m from it
        (5.0, 5.65, True),  # 0.15 m above the top face
        (6.1, 5.6, True),  # corner at distance hypot(0.1, 0.1) = 0.141
        (6.15, 5.65, False),  # corner at distance hypot(0.15, 0.15) = 0.212
        (5.0, 5.0, True),  # inside
    ],
)
def test_collides_with_axis_aligned_box_worked_by_hand(x: float, y: float, expected: bool) -> None:
    world = _one_box()
    hit = world.collides(torch.tensor([[x, y]]), 0.2, torch.zeros(1, dtype=torch.long))
    assert bool(hit[0]) is expected


def test_collides_with_rotated_box_uses_its_orientation() -> None:
    world = _one_box(yaw=math.pi / 2)  # now 1 m tall (y), 0.5 m wide (x) half-sizes
    wi = torch.zeros(2, dtype=torch.long)
    pos = torch.tensor([[5.0, 6.15], [5.75, 5.0]])
    assert world.collides(pos, 0.2, wi).tolist() == [True, False]
    c = world.clearance(pos[:, None], wi)[:, 0]
    assert c.tolist() == pytest.approx([0.15, 0.25], abs=1e-5)


def test_clearance_is_capped_far_from_boxes() -> None:
    world = _one_box()
    c = world.clearance(torch.tensor([[[5.0, 9.0], [9.5, 5.0]]]), torch.zeros(1, dtype=torch.long), cap=2.0)
    assert c[0].tolist() == pytest.approx([2.0, 2.0])


def test_compiled_clearance_equals_eager_for_shapes_off_the_buckets(monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled kernel sees the envs padded to a power of two: its result on odd sizes
    and a strided view of the points (as DWA's rollouts pass) is the eager one."""
    from cenav.world import kernels

    g = torch.Generator().manual_seed(3)
    E, P, K, cap = 600, 345, 37, 2.0  # E * P * K above COMPILE_MIN_PAIRS; none a power of two
    xyz = torch.rand(E, P, 3, generator=g) * 6.0
    points = xyz[..., :2]  # a strided view, as DWA's rollouts pass
    boxes = torch.cat([torch.rand(E, K, 2, generator=g) * 6.0, torch.rand(E, K, 2, generator=g) * 0.4 + 0.05,
                       torch.rand(E, K, 1, generator=g) * math.pi], dim=-1)
    from cenav.world.geometry import pack_boxes

    geom = pack_boxes(boxes, torch.rand(E, K, generator=g) > 0.2)  # (E, K + 1, 6), dummy rows
    monkeypatch.setenv("CENAV_COMPILE", "0")
    eager = kernels.clearance_lists(points, geom, cap)
    monkeypatch.setenv("CENAV_COMPILE", "1")
    compiled = kernels.clearance_lists(points, geom, cap)
    assert "clearance" in kernels._compiled and not kernels._compile_failed
    assert compiled.shape == (E, P) and torch.allclose(eager, compiled, atol=1e-5)
