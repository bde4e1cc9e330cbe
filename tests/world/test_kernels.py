"""When the world kernels compile, and that the eager path's chunks do not change a result."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest
import torch

from cenav.world import kernels
from cenav.world.geometry import pack_boxes


def _geom(E: int, K: int, g: torch.Generator) -> torch.Tensor:
    """(E, K + 1, 6) packed random boxes in a 6 m square, some rows invalid (dummy)."""
    boxes = torch.cat([torch.rand(E, K, 2, generator=g) * 6.0, torch.rand(E, K, 2, generator=g) * 0.4 + 0.05,
                       torch.rand(E, K, 1, generator=g) * math.pi], dim=-1)
    return pack_boxes(boxes, torch.rand(E, K, generator=g) > 0.2)


def _compile_spy(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Record the kernels `_run` would compile; run them eagerly instead (no warm-up)."""
    asked: list[str] = []

    def spy(name: str, fn: Callable[..., Any], dynamic: bool) -> Callable[..., Any]:
        asked.append(name)
        return fn

    monkeypatch.setenv("CENAV_COMPILE", "1")
    monkeypatch.setattr(kernels, "_get_compiled", spy)
    return asked


def test_a_batch_below_the_smallest_bucket_runs_eager_and_one_at_it_compiles(monkeypatch: pytest.MonkeyPatch) -> None:
    asked = _compile_spy(monkeypatch)
    g = torch.Generator().manual_seed(0)
    P, K = 3430, 32  # DWA: 343 candidates x 10 rollout points, 32 listed boxes
    small = kernels.MIN_BUCKET - 1
    assert small * P * K >= kernels.COMPILE_MIN_PAIRS  # large enough by the per-call rule
    kernels.clearance_lists(torch.rand(small, P, 2, generator=g) * 6.0, _geom(small, K, g), 2.0)
    kernels.scan_lists(*(torch.rand(small, generator=g) * 6.0 for _ in range(3)), _geom(small, 64, g), 144, 4.0)
    assert asked == []  # padded to 64 envs it would have done up to 64x its work
    E = kernels.MIN_BUCKET
    kernels.clearance_lists(torch.rand(E, P, 2, generator=g) * 6.0, _geom(E, K, g), 2.0)
    kernels.scan_lists(*(torch.rand(E, generator=g) * 6.0 for _ in range(3)), _geom(E, 64, g), 144, 4.0)
    assert asked == ["clearance", "scan"]


def test_eager_chunks_give_the_result_of_one_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CENAV_COMPILE", "0")
    g = torch.Generator().manual_seed(1)
    E, P, K, M = 37, 50, 21, 900
    points, geom = torch.rand(E, P, 2, generator=g) * 6.0, _geom(E, K, g)
    pose = [torch.rand(E, generator=g) * 6.0 for _ in range(3)]
    flat = [torch.rand(M, generator=g) * 6.0 for _ in range(2)]
    ang = torch.rand(M, generator=g) * 2 * math.pi
    mgeom = _geom(M, K, g)

    def queries() -> list[torch.Tensor]:
        return [kernels.clearance_lists(points, geom, 2.0), kernels.scan_lists(*pose, geom, 144, 4.0),
                kernels.points_geom(*flat, mgeom, 2.0), kernels.rays_geom(*flat, ang.cos(), ang.sin(), mgeom, 4.0)]

    monkeypatch.setattr(kernels, "_EAGER_CHUNK", 10**9)
    whole = queries()
    monkeypatch.setattr(kernels, "_EAGER_CHUNK", 1000)  # chunks of 1 env / 45 queries
    for one, chunked in zip(whole, queries(), strict=True):
        assert torch.equal(one, chunked)
