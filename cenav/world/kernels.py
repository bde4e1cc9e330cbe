"""Hot kernels of the world queries, with optional `torch.compile`.

The per-cell kernels evaluate every (env, ray, listed box) triple; eager torch materialises
each (E, R, K) intermediate, so the kernels are compiled with raised inductor fusion
thresholds, which fuses the whole ray–box expression and the min over boxes into one loop
(docs/DESIGN.md §5: 64 ms -> 6 ms per scan at E = 1024, K = 64).

Compilation is used when it is enabled (`CENAV_COMPILE`, default on; `CENAV_COMPILE=0`
disables it) and the problem is large enough to amortise the warm-up
(>= `COMPILE_MIN_PAIRS` evaluations, and for the static per-env kernels a batch of at least
`MIN_BUCKET` envs, so that padding to a bucket at most doubles the work); a compile failure
logs one warning and falls back to eager for the rest of the process. The eager path works
in chunks of `_EAGER_CHUNK` evaluations, small enough that each intermediate stays in the
core's cache (docs/DESIGN.md §5, "Small batches run eager").
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import torch
from torch import Tensor

from cenav.world.geometry import line_box_distances, point_box_distance, ray_box_distance

__all__ = [
    "COMPILE_MIN_PAIRS",
    "MIN_BUCKET",
    "clearance_lists",
    "compile_enabled",
    "eager_only",
    "points_geom",
    "points_indexed",
    "ray_directions",
    "rays_geom",
    "rays_indexed",
    "scan_lists",
]

log = logging.getLogger(__name__)

# Smallest number of (query, box) evaluations for which the compiled kernel is used: a
# 100-env evaluation (460k per dense scan) and the flagged rays of a 1024-env scan run
# compiled, one-off small queries (short scripts, ~30-env resets) stay eager. The choice
# depends on the call alone, never on what ran before, so results do not depend on the
# history of the process.
COMPILE_MIN_PAIRS = 200_000
# Static kernels see batch sizes padded to powers of two >= MIN_BUCKET (a handful of
# compiles per process). A batch of fewer envs runs eager: padded, a 4-env DWA step did 16x
# its work, and the smoke suite's DWA evaluation took 10-18 s compiled against 3-4 s eager.
MIN_BUCKET = 64
# Eager path: evaluations per chunk. 2**18 keeps each float32 intermediate at 1 MiB, within
# the core's cache; 4M (16 MiB each) made the eager DWA evaluation of `quick` ~1.5x slower.
_EAGER_CHUNK = 1 << 18
_INDUCTOR_OPTIONS = {
    "realize_opcount_threshold": 1000,
    "realize_reads_threshold": 1000,
    "realize_acc_reads_threshold": 1000,
    "realize_cpu_opcount_threshold": 1000,
    "realize_cpu_acc_reads_threshold": 1000,
}
_compiled: dict[str, Callable[..., Any]] = {}
_compile_failed = False
_eager_depth: ContextVar[int] = ContextVar("cenav_eager_depth", default=0)


def compile_enabled() -> bool:
    """Whether kernels may be compiled: env var CENAV_COMPILE (default "1"), no failure, and
    not inside `eager_only()`."""
    if _compile_failed or _eager_depth.get() > 0:
        return False
    return os.environ.get("CENAV_COMPILE", "1") not in ("0", "false", "")


@contextmanager
def eager_only() -> Iterator[None]:
    """Run the kernels eagerly inside this block (one-off queries not worth a compile)."""
    token = _eager_depth.set(_eager_depth.get() + 1)
    try:
        yield
    finally:
        _eager_depth.reset(token)


def ray_directions(yaw: Tensor, num_rays: int) -> tuple[Tensor, Tensor]:
    """World-frame unit directions (E, R) of rays at body angles 2*pi*i/R (CCW, ray 0 ahead)."""
    body = torch.arange(num_rays, device=yaw.device, dtype=torch.float32) * (2 * math.pi / num_rays)
    ang = yaw[:, None] + body[None, :]
    return torch.cos(ang), torch.sin(ang)


def _scan_lists_eager(x: Tensor, y: Tensor, yaw: Tensor, geom: Tensor, num_rays: int, max_range: float) -> Tensor:
    """t_i = min_k ray_box(o, d_i, box_k): (E,), (E,), (E,), (E, K, 6) -> (E, R).

    With R even, rays i and i + R/2 are opposite: one slab interval per line serves both
    (`line_box_distances`), halving the ray–box work.
    """
    if num_rays % 2 == 0:
        half = num_rays // 2
        dx, dy = ray_directions(yaw, num_rays)
        fwd, bwd = line_box_distances(
            x[:, None, None], y[:, None, None], dx[:, :half, None], dy[:, :half, None], geom[:, None], max_range
        )
        return torch.cat([fwd.amin(-1), bwd.amin(-1)], dim=1)
    dx, dy = ray_directions(yaw, num_rays)
    t = ray_box_distance(
        x[:, None, None], y[:, None, None], dx[:, :, None], dy[:, :, None], geom[:, None], max_range
    )
    return t.amin(-1)


def _clearance_lists_eager(points: Tensor, geom: Tensor, cap: float) -> Tensor:
    """c_p = min(cap, min_k dist(p, box_k)): (E, P, 2), (E, K, 6) -> (E, P)."""
    d = point_box_distance(points[..., 0, None], points[..., 1, None], geom[:, None])
    return d.amin(-1).clamp(max=cap)


def _rays_geom_eager(x: Tensor, y: Tensor, dx: Tensor, dy: Tensor, geom: Tensor, max_range: float) -> Tensor:
    """t_m = min_k ray_box(o_m, d_m, box_mk): (M,) x4, (M, K, 6) -> (M,)."""
    return ray_box_distance(x[:, None], y[:, None], dx[:, None], dy[:, None], geom, max_range).amin(-1)


def _points_geom_eager(px: Tensor, py: Tensor, geom: Tensor, cap: float) -> Tensor:
    """c_m = min(cap, min_k dist(p_m, box_mk)): (M,) x2, (M, K, 6) -> (M,)."""
    return point_box_distance(px[:, None], py[:, None], geom).amin(-1).clamp(max=cap)


def _get_compiled(name: str, fn: Callable[..., Any], dynamic: bool) -> Callable[..., Any]:
    if name not in _compiled:
        _compiled[name] = torch.compile(fn, dynamic=dynamic, options=_INDUCTOR_OPTIONS)
    return _compiled[name]


def _run(name: str, fn: Callable[..., Any], pairs: int, *args: object, dynamic: bool = False) -> Any:
    """Run the compiled `fn` if enabled and worthwhile; None means: use the eager path."""
    global _compile_failed
    if pairs < COMPILE_MIN_PAIRS or not compile_enabled():
        return None
    try:
        return _get_compiled(name, fn, dynamic)(*args)
    except Exception as exc:  # compile toolchain missing or broken: stay correct, go eager
        _compile_failed = True
        log.warning("torch.compile of %s failed (%s); using the eager kernels", name, exc)
        return None


def _next_bucket(n: int) -> int:
    """Batch sizes are padded to a power of two (>= MIN_BUCKET) before a static-shape compiled call,
    so varying batch sizes (e.g. partial resets) compile a handful of kernels, not one each."""
    return max(MIN_BUCKET, 1 << (n - 1).bit_length())


def _run_bucketed(name: str, fn: Callable[..., Tensor], pairs: int, tensors: tuple[Tensor, ...], *scalars: object) -> Tensor | None:
    """`_run` on `tensors` zero-padded along dim 0 to `_next_bucket`; the result is cut back.
    None (use the eager path) below `MIN_BUCKET` envs, where padding would multiply the work."""
    n = tensors[0].shape[0]
    if n < MIN_BUCKET or pairs < COMPILE_MIN_PAIRS or not compile_enabled():
        return None
    nb = _next_bucket(n)
    if nb != n:
        tensors = tuple(torch.cat([t, t.new_zeros((nb - n, *t.shape[1:]))]) for t in tensors)
    out = _run(name, fn, pairs, *tensors, *scalars)
    return None if out is None else out[:n]


def scan_lists(x: Tensor, y: Tensor, yaw: Tensor, geom: Tensor, num_rays: int, max_range: float) -> Tensor:
    """Nearest hit over the listed boxes of each env.

    Args:
        x, y, yaw: (E,) ray origins [m] and headings [rad].
        geom: (E, K, 6) packed boxes listed for each env.
        num_rays: R; max_range: clip [m].
    Returns:
        (E, R) distances [m] (max_range on a miss).
    """
    E, K = geom.shape[:2]
    out = _run_bucketed("scan", _scan_lists_eager, E * num_rays * K, (x, y, yaw, geom), num_rays, max_range)
    if out is not None:
        return out
    step = max(1, _EAGER_CHUNK // max(1, num_rays * K))
    parts = [
        _scan_lists_eager(x[i : i + step], y[i : i + step], yaw[i : i + step], geom[i : i + step], num_rays, max_range)
        for i in range(0, E, step)  # memory chunks, not a per-env loop
    ]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def clearance_lists(points: Tensor, geom: Tensor, cap: float) -> Tensor:
    """Clearance over the listed boxes: (E, P, 2), (E, K, 6) -> (E, P) [m], capped at `cap`."""
    E, P = points.shape[:2]
    K = geom.shape[1]
    out = _run_bucketed("clearance", _clearance_lists_eager, E * P * K, (points, geom), cap)
    if out is not None:
        return out
    step = max(1, _EAGER_CHUNK // max(1, P * K))
    parts = [_clearance_lists_eager(points[i : i + step], geom[i : i + step], cap) for i in range(0, E, step)]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def rays_geom(x: Tensor, y: Tensor, dx: Tensor, dy: Tensor, geom: Tensor, max_range: float) -> Tensor:
    """Nearest hit of M individual rays over their own box sets: (M,) x4, (M, K, 6) -> (M,) [m]."""
    M, K = geom.shape[:2]
    out = _run("rays", _rays_geom_eager, M * K, x, y, dx, dy, geom, max_range, dynamic=True)
    if out is not None:
        return out
    step = max(1, _EAGER_CHUNK // max(1, K))
    parts = [
        _rays_geom_eager(x[i : i + step], y[i : i + step], dx[i : i + step], dy[i : i + step], geom[i : i + step], max_range)
        for i in range(0, M, step)  # memory chunks
    ]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def points_geom(px: Tensor, py: Tensor, geom: Tensor, cap: float) -> Tensor:
    """Clearance of M individual points over their own box sets: (M,) x2, (M, K, 6) -> (M,) [m]."""
    M, K = geom.shape[:2]
    out = _run("points", _points_geom_eager, M * K, px, py, geom, cap, dynamic=True)
    if out is not None:
        return out
    step = max(1, _EAGER_CHUNK // max(1, K))
    parts = [_points_geom_eager(px[i : i + step], py[i : i + step], geom[i : i + step], cap) for i in range(0, M, step)]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def _rays_indexed_eager(
    x: Tensor, y: Tensor, dx: Tensor, dy: Tensor, rows: Tensor, lists: Tensor, base: Tensor, packed: Tensor, max_range: float
) -> Tensor:
    """Like `rays_geom`, with the box gather inside (fused when compiled): ray m uses boxes
    packed[base_m + lists[rows_m, k]]."""
    geom = packed[lists[rows].long() + base[:, None]]
    return _rays_geom_eager(x, y, dx, dy, geom, max_range)


def _points_indexed_eager(px: Tensor, py: Tensor, rows: Tensor, lists: Tensor, base: Tensor, packed: Tensor, cap: float) -> Tensor:
    """Like `points_geom`, with the box gather inside (fused when compiled)."""
    geom = packed[lists[rows].long() + base[:, None]]
    return _points_geom_eager(px, py, geom, cap)


def rays_indexed(
    x: Tensor, y: Tensor, dx: Tensor, dy: Tensor, rows: Tensor, lists: Tensor, base: Tensor, packed: Tensor, max_range: float
) -> Tensor:
    """Nearest hit of M rays over their own box lists without materialising the (M, K, 6)
    gather when compiled.

    Args:
        x, y, dx, dy: (M,) origins [m] and unit directions; rows: (M,) long rows of `lists`;
        lists: (L, K) int32 box indices within a world; base: (M,) long offset of the ray's
        world in `packed`; packed: (W * (B + 1), 6) packed boxes; max_range: [m].
    Returns:
        (M,) distances [m].
    """
    M, K = rows.shape[0], lists.shape[1]
    out = _run("rays_indexed", _rays_indexed_eager, M * K, x, y, dx, dy, rows, lists, base, packed, max_range, dynamic=True)
    if out is not None:
        return out
    step = max(1, _EAGER_CHUNK // max(1, K))
    parts = [
        _rays_indexed_eager(x[s], y[s], dx[s], dy[s], rows[s], lists, base[s], packed, max_range)
        for s in (slice(i, i + step) for i in range(0, M, step))  # memory chunks
    ]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def points_indexed(px: Tensor, py: Tensor, rows: Tensor, lists: Tensor, base: Tensor, packed: Tensor, cap: float) -> Tensor:
    """Clearance of M points over their own box lists (see `rays_indexed`): (M,) -> (M,) [m]."""
    M, K = rows.shape[0], lists.shape[1]
    out = _run("points_indexed", _points_indexed_eager, M * K, px, py, rows, lists, base, packed, cap, dynamic=True)
    if out is not None:
        return out
    step = max(1, _EAGER_CHUNK // max(1, K))
    parts = [
        _points_indexed_eager(px[s], py[s], rows[s], lists, base[s], packed, cap)
        for s in (slice(i, i + step) for i in range(0, M, step))  # memory chunks
    ]
    return parts[0] if len(parts) == 1 else torch.cat(parts)

