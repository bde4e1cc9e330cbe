"""A suite's World: the copies of a wall that pad its levels are invalid rows, so the spatial
index certifies the queries near that wall, and every query answers as with the copies (up to
float32 rounding: a ray that the copies sent to the all-boxes pass is now cast by tier 1's
two-sided slab kernel, another order of the same float32 operations)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cenav.eval.suite import get_suite
from cenav.world.geometry import point_box_distance
from cenav.world.kernels import eager_only
from cenav.world.world import World


@pytest.fixture(scope="module")
def worlds() -> tuple[World, World]:
    suite = get_suite("quick")
    b = torch.from_numpy(suite.boxes)
    with_copies = World(b, torch.ones(b.shape[:2], dtype=torch.bool), torch.full((b.shape[0], 2), suite.size))
    return suite.world(), with_copies


def test_every_distinct_box_is_valid_once_and_the_stored_layout_is_unchanged() -> None:
    suite = get_suite("quick")
    world = suite.world()
    assert torch.equal(world.boxes, torch.from_numpy(suite.boxes))  # the checksummed boxes, padding kept
    for lv, n_o in enumerate(suite.levels):
        kept = world.boxes[lv][world.valid[lv]]
        assert kept.shape[0] == n_o + 4  # the forest and its four walls
        assert torch.unique(kept, dim=0).shape[0] == kept.shape[0]


def _near_the_padding_wall(with_copies: World, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """n poses 0.5-3 m from the wall copied into the padding (the last row), in levels 0-2."""
    g = torch.Generator().manual_seed(seed)
    lv = torch.randint(0, 3, (16 * n,), generator=g)
    pos = 0.3 + torch.rand(16 * n, 2, generator=g) * 39.4
    wall = with_copies.index.packed[lv, with_copies.boxes.shape[1] - 1]  # (16 n, 6) packed copy
    d = point_box_distance(pos[:, 0], pos[:, 1], wall)
    keep = ((d > 0.5) & (d < 3.0)).nonzero(as_tuple=True)[0][:n]
    assert keep.shape[0] == n
    yaw = torch.rand(n, generator=g) * 2 * math.pi
    return pos[keep], yaw, lv[keep]


def test_queries_near_the_padding_wall_match_those_with_its_copies_and_need_no_fallback(
    worlds: tuple[World, World], monkeypatch: pytest.MonkeyPatch
) -> None:
    deduped, with_copies = worlds
    with eager_only():  # the eager kernels: a unit test is not worth a compile
        pos, yaw, lv = _near_the_padding_wall(with_copies, 256, seed=0)
        want_scan = with_copies.scan(pos, yaw, lv)
        want_clear = with_copies.clearance(pos[:, None], lv, cap=1.5)

        fallbacks: list[int] = []
        for name in ("_rays_tier2", "_points_tier2"):
            real = getattr(World, name)

            def spy(self: World, *args: object, _real: object = real) -> torch.Tensor:
                fallbacks.append(int(args[0].shape[0]))  # type: ignore[attr-defined]
                return _real(self, *args)  # type: ignore[operator]

            monkeypatch.setattr(World, name, spy)
        got_scan = deduped.scan(pos, yaw, lv)
        got_clear = deduped.clearance(pos[:, None], lv, cap=1.5)
        torch.testing.assert_close(got_scan, want_scan, rtol=0.0, atol=1e-4)  # [m]
        assert torch.equal(got_clear, want_clear)
        assert fallbacks == []  # tier 1 certifies every ray and point there
        assert float(np.mean(want_scan.numpy() < 4.0)) > 0.2  # the poses do see the wall
