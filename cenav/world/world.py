"""World: a batch of 2-D worlds made of oriented boxes, with exact scan/clearance/collision.

Exactness scheme. Queries go through a uniform-grid spatial index (`cenav.world.index`,
1 m cells): a query at q reads the K boxes nearest to its cell centre p_c and is certified
by r_cert(q) = D_{K+1} - ||q - p_c||, D_{K+1} the distance from p_c to the nearest unlisted
box — no unlisted box is closer to q than r_cert, so a ray hit (or a clearance) <= r_cert is
exact. Points above it go to tier 2 (the 4K nearest boxes, same certificate); rays go
first to the list of their world-frame direction sector (certified by the nearest unlisted
box reachable in that sector), then to the 4K list; what is still uncertified goes to every
box of its world. Each tier is one batched gather over the flagged queries.
Results are therefore exact up to float32 rounding in any density, not only probable.
Tier 1 of the scan casts one slab interval per line and reads off both opposite rays
(R even), and runs under torch.compile when enabled (`cenav.world.kernels`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from cenav.errors import ConfigError
from cenav.world.index import OFF_MARGIN, SpatialIndex, build_index
from cenav.world.kernels import (
    clearance_lists,
    points_geom,
    points_indexed,
    ray_directions,
    rays_geom,
    rays_indexed,
    scan_lists,
)

__all__ = ["World", "concat_worlds"]

# Fallback evaluations held in memory at once (flagged queries x boxes).
_FALLBACK_CHUNK = 4_000_000


@dataclass(frozen=True)
class World:
    """W worlds of oriented boxes; the walls closing each world are boxes too.

    Attributes:
        boxes: (W, B, 5) float32 boxes (cx, cy [m], hx, hy half-sizes [m], yaw [rad]);
            padding rows are invalid.
        valid: (W, B) bool, which rows are real boxes.
        extent: (W, 2) float32, world w spans [0, extent_x] x [0, extent_y] [m].
        cell_size: spatial-index grid pitch [m].
        k: boxes listed per cell (None: chosen from the box density, see `auto_k`).
        index: the spatial index, built at construction when not given.
    """

    boxes: Tensor
    valid: Tensor
    extent: Tensor
    cell_size: float = 1.0
    k: int | None = None
    index: SpatialIndex = field(default=None, repr=False, compare=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        b, v, e = self.boxes, self.valid, self.extent
        if b.ndim != 3 or b.shape[-1] != 5:
            raise ConfigError(f"world boxes must have shape (W, B, 5), got {tuple(b.shape)}")
        if v.shape != b.shape[:2] or v.dtype != torch.bool:
            raise ConfigError(f"world valid must be a bool tensor of shape {tuple(b.shape[:2])}")
        if e.shape != (b.shape[0], 2):
            raise ConfigError(f"world extent must have shape ({b.shape[0]}, 2), got {tuple(e.shape)}")
        if b.shape[1] == 0:
            raise ConfigError("a world needs at least one box")
        if not bool(torch.isfinite(b).all()) or bool((b[..., 2:4] < 0).any()):
            raise ConfigError("world boxes must be finite with non-negative half-sizes")
        object.__setattr__(self, "boxes", b.float())
        object.__setattr__(self, "extent", e.float())
        if self.index is None:
            index = build_index(self.boxes, v, self.extent, self.cell_size, self.k)
            object.__setattr__(self, "index", index)

    @property
    def num_worlds(self) -> int:
        """W."""
        return int(self.boxes.shape[0])

    @property
    def device(self) -> torch.device:
        """Device of the tensors."""
        return self.boxes.device

    def to(self, device: torch.device | str) -> World:
        """Copy of the world (and its index) on `device`."""
        return World(
            self.boxes.to(device),
            self.valid.to(device),
            self.extent.to(device),
            self.cell_size,
            self.k,
            self.index.to(device),
        )

    def subset(self, idx: Tensor) -> World:
        """The worlds `idx` ((W',) long) as a new World, index reused."""
        idx = idx.to(self.device).long()
        return World(
            self.boxes[idx], self.valid[idx], self.extent[idx], self.cell_size, self.k, self.index.subset(idx)
        )

    # ----------------------------------------------------------------- queries
    def _lists(self, x: Tensor, y: Tensor, world_idx: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Listed boxes (E, K, 6), flat cell (E,), and the cell centre (cx, cy) of points (E,)."""
        ind = self.index
        cell = ind.cell_of(x, y)
        geom = self._tier1_geometry(world_idx, cell)
        ccx, ccy = ind.cell_centre(cell)
        return geom, cell, ccx, ccy

    def _tier1_geometry(self, world_idx: Tensor, cell: Tensor) -> Tensor:
        """Packed boxes (E, K, 6) of the tier-1 lists of cells `cell` (E,) in worlds (E,)
        (two flat index_select gathers: several times faster than advanced indexing)."""
        ind = self.index
        G, B1, K = ind.cell_boxes.shape[1], ind.packed.shape[1], ind.k
        listed = ind.cell_boxes.reshape(-1, K).index_select(0, world_idx * G + cell).long()
        flat = (listed + (world_idx * B1)[:, None]).reshape(-1)
        return ind.packed.reshape(-1, 6).index_select(0, flat).reshape(-1, K, 6)

    def scan(
        self,
        pos: Tensor,
        yaw: Tensor,
        world_idx: Tensor,
        num_rays: int = 144,
        max_range: float = 4.0,
    ) -> Tensor:
        """Exact 2-D LiDAR scan (paper §3.3.2: 144 rays over 360 deg, 4 m range).

        Ray i points at body angle 2*pi*i/R (CCW, ray 0 along the heading); its value is
        the distance to the first box surface along it, clipped to max_range (0 when the
        origin is inside a box).

        Args:
            pos: (E, 2) origins [m]; yaw: (E,) headings [rad]; world_idx: (E,) long.
            num_rays: R; max_range: [m].
        Returns:
            (E, R) float32 distances [m].
        """
        world_idx = world_idx.long()
        x, y = pos[:, 0].float(), pos[:, 1].float()
        yaw = yaw.float()
        ind = self.index
        cell = ind.cell_of(x, y)
        ccx, ccy = ind.cell_centre(cell)
        off = torch.hypot(x - ccx, y - ccy)
        geom = self._tier1_geometry(world_idx, cell)
        t = scan_lists(x, y, yaw, geom, num_rays, max_range)
        # r_cert = D_{K+1} - ||q - p_c||: hits beyond it may hide an unlisted box.
        flagged = t > (ind.cert[world_idx, cell] - off)[:, None]
        if bool(flagged.any()):
            env, ray = flagged.nonzero(as_tuple=True)
            dx, dy = ray_directions(yaw, num_rays)
            t[env, ray] = self._rays_tier2(
                x[env], y[env], dx[env, ray], dy[env, ray], world_idx[env], cell[env], off[env], max_range
            )
        return t

    def _rays_tier2(
        self, x: Tensor, y: Tensor, dx: Tensor, dy: Tensor, w: Tensor, cell: Tensor, off: Tensor, max_range: float
    ) -> Tensor:
        """Rays (M,) not certified by tier 1: their sector list (certified by the sector's
        D_s, see `cenav.world.index`), then `_rays_tier3` where still needed."""
        ind = self.index
        S = ind.sectors
        # world-frame sector of the ray direction; the index's angular margin absorbs rounding
        sec = torch.clamp((torch.remainder(torch.atan2(dy, dx), 2 * math.pi) * (S / (2 * math.pi))).floor(), 0, S - 1)
        rows = (w * ind.sector_boxes.shape[1] + cell) * S + sec.long()
        lists = ind.sector_boxes.reshape(-1, ind.k_sector)
        t = rays_indexed(x, y, dx, dy, rows, lists, w * ind.packed.shape[1], ind.packed.reshape(-1, 6), max_range)
        # points outside the grid (off > h) are not covered by the sector reachability test
        flagged = (t > ind.sector_cert.reshape(-1)[rows] - off) | (off > ind.half_diagonal + OFF_MARGIN)
        if bool(flagged.any()):
            (m,) = flagged.nonzero(as_tuple=True)
            t[m] = self._rays_tier3(x[m], y[m], dx[m], dy[m], w[m], cell[m], off[m], max_range)
        return t

    def _rays_tier3(
        self, x: Tensor, y: Tensor, dx: Tensor, dy: Tensor, w: Tensor, cell: Tensor, off: Tensor, max_range: float
    ) -> Tensor:
        """Rays (M,) not certified by their sector list: the isotropic 4K list, then all boxes."""
        return self._long_list_then_all(rays_indexed, rays_geom, (x, y, dx, dy), w, cell, off, max_range)

    def _points_tier2(self, px: Tensor, py: Tensor, w: Tensor, cell: Tensor, off: Tensor, cap: float) -> Tensor:
        """Points (M,) not certified by tier 1: tier-2 list, then all boxes where still needed."""
        return self._long_list_then_all(points_indexed, points_geom, (px, py), w, cell, off, cap)

    def _long_list_then_all(
        self,
        indexed: Callable[..., Tensor],
        over_all: Callable[..., Tensor],
        queries: tuple[Tensor, ...],
        w: Tensor,
        cell: Tensor,
        off: Tensor,
        last: float,
    ) -> Tensor:
        """indexed(*queries) over the 4K list, certified by D_{K2+1} - off; the queries it
        cannot certify again with over_all(*queries) against every box of their world."""
        rows, base, lists, packed = self._tier2_rows(w, cell)
        v = indexed(*queries, rows, lists, base, packed, last)
        flagged = v > self.index.cert2[w, cell] - off
        if bool(flagged.any()):
            (m,) = flagged.nonzero(as_tuple=True)
            v[m] = self._chunked_all(over_all, w[m], *(q[m] for q in queries), last)
        return v

    def _tier2_rows(self, w: Tensor, cell: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Flat views for the tier-2 kernels: list row w * G + cell, box offset w * (B + 1),
        the (W * G, K2) lists and the (W * (B + 1), 6) packed boxes."""
        ind = self.index
        G, B1 = ind.cell_boxes2.shape[1], ind.packed.shape[1]
        return w * G + cell, w * B1, ind.cell_boxes2.reshape(-1, ind.cell_boxes2.shape[2]), ind.packed.reshape(-1, 6)

    def _chunked_all(self, fn: Callable[..., Tensor], w: Tensor, *args: Any) -> Tensor:
        """fn(*query_args, all boxes of the query's world, last_arg) over memory chunks -> (M,)."""
        *qs, last = args
        step = max(1, _FALLBACK_CHUNK // self.index.packed.shape[1])
        out = torch.empty_like(qs[0])
        for i in range(0, w.shape[0], step):  # memory chunks of flagged queries
            s = slice(i, i + step)
            out[s] = fn(*(q[s] for q in qs), self.index.packed[w[s]], last)
        return out

    def clearance(self, points: Tensor, world_idx: Tensor, cap: float = 2.0) -> Tensor:
        """Distance from points to the nearest box surface, 0 inside a box.

        Each env's points share the box list of the cell holding their mean; each point is
        certified by r_cert(q) = D_{K+1} - ||q - p_c|| and recomputed against all boxes when
        its value exceeds it, so the result is exact wherever it is below `cap`.

        Args:
            points: (E, P, 2) [m]; world_idx: (E,) long; cap: [m].
        Returns:
            (E, P) float32 clearance [m], min(true clearance, cap).
        """
        world_idx = world_idx.long()
        points = points.float()
        ref = points.mean(1)
        geom, cell, ccx, ccy = self._lists(ref[:, 0], ref[:, 1], world_idx)
        c = clearance_lists(points, geom, cap)
        off = torch.hypot(points[..., 0] - ccx[:, None], points[..., 1] - ccy[:, None])  # (E, P)
        flagged = c > self.index.cert[world_idx, cell][:, None] - off
        if bool(flagged.any()):
            env, pt = flagged.nonzero(as_tuple=True)
            c[env, pt] = self._points_tier2(
                points[env, pt, 0], points[env, pt, 1], world_idx[env], cell[env], off[env, pt], cap
            )
        return c

    def collides(self, pos: Tensor, radius: float | Tensor, world_idx: Tensor) -> Tensor:
        """Whether a disc of `radius` [m] (float or (E,)) centred at pos (E, 2) overlaps a box:
        clearance(pos) < radius. Returns (E,) bool."""
        r = torch.as_tensor(radius, dtype=torch.float32, device=pos.device)
        cap = float(r.max()) + 1.0
        c = self.clearance(pos[:, None, :], world_idx, cap=cap)[:, 0]
        return c < r


def concat_worlds(worlds: list[World], cell_size: float = 1.0, k: int | None = None) -> World:
    """Stack worlds (padding box lists to the longest) into one World; the index is rebuilt."""
    if not worlds:
        raise ConfigError("concat_worlds needs at least one world")
    B = max(w.boxes.shape[1] for w in worlds)
    boxes, valid = [], []
    for w in worlds:  # over input batches, not envs
        pad = B - w.boxes.shape[1]
        boxes.append(torch.nn.functional.pad(w.boxes, (0, 0, 0, pad)))
        valid.append(torch.nn.functional.pad(w.valid, (0, pad), value=False))
    extent = torch.cat([w.extent for w in worlds])
    return World(torch.cat(boxes), torch.cat(valid), extent, cell_size, k)

