"""Spatial index of a batch of box worlds: per grid cell the K nearest boxes and a certificate.

Exactness scheme (used by `World.scan`, `World.clearance`, `World.collides`):
for a cell with centre p_c, the list holds the K boxes nearest to p_c (exact point–box
distance) and `cert` holds D_{K+1}, the distance from p_c to the nearest box *not* in the
list. By the triangle inequality, for any query point q every unlisted box is at least
    r_cert(q) = D_{K+1} - ||q - p_c||
away from q. So a ray from q whose nearest listed hit is at t <= r_cert(q) cannot be
blocked earlier by an unlisted box, and a clearance value c <= r_cert(q) is exact. The
rare queries that fail this test are recomputed with a second, longer list (tier 2, K2 = 4K
boxes, certified the same way by its own D_{K2+1}), and the even rarer ones that fail that
too against all boxes of their world — each tier one batched gather over the flagged
queries — which makes every result exact, not only probable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from cenav.world.geometry import pack_boxes, point_box_distance

__all__ = ["SpatialIndex", "auto_k", "build_index"]

# Safety margin subtracted from the certificate against float32 rounding [m].
_CERT_EPS = 1.0e-4
# Upper bound of distance evaluations held in memory at once while building.
_BUILD_CHUNK = 8_000_000


@dataclass(frozen=True)
class SpatialIndex:
    """Uniform-grid index over W worlds (grid origin at (0, 0)).

    Attributes:
        cell_size: grid pitch [m].
        nx, ny: number of cells along x and y (covering the largest extent).
        packed: (W, B + 1, 6) boxes (cx, cy, cos, sin, hx, hy); row B and invalid rows are
            a far-away dummy box.
        cell_boxes: (W, ny * nx, K) int32, per cell the K nearest boxes (dummy-padded).
        cert: (W, ny * nx) float32, D_{K+1} - eps: distance from the cell centre to the
            nearest unlisted box [m] (inf when every box is listed).
        cell_boxes2, cert2: the same for a second, longer list of K2 boxes (tier 2), read
            only by the queries that tier 1 cannot certify.
    """

    cell_size: float
    nx: int
    ny: int
    packed: Tensor
    cell_boxes: Tensor
    cert: Tensor
    cell_boxes2: Tensor
    cert2: Tensor

    @property
    def k(self) -> int:
        """Boxes listed per cell."""
        return int(self.cell_boxes.shape[-1])

    def cell_of(self, x: Tensor, y: Tensor) -> Tensor:
        """Flat cell index iy * nx + ix of points (clamped to the grid), same shape as x."""
        ix = torch.clamp((x / self.cell_size).floor(), 0, self.nx - 1).long()
        iy = torch.clamp((y / self.cell_size).floor(), 0, self.ny - 1).long()
        return iy * self.nx + ix

    def cell_centre(self, cell: Tensor) -> tuple[Tensor, Tensor]:
        """Centres (x, y) [m] of flat cell indices."""
        ix = (cell % self.nx).to(torch.float32)
        iy = torch.div(cell, self.nx, rounding_mode="floor").to(torch.float32)
        return (ix + 0.5) * self.cell_size, (iy + 0.5) * self.cell_size

    def subset(self, idx: Tensor) -> SpatialIndex:
        """Index of the worlds `idx` (long (W',))."""
        return SpatialIndex(
            self.cell_size,
            self.nx,
            self.ny,
            self.packed[idx],
            self.cell_boxes[idx],
            self.cert[idx],
            self.cell_boxes2[idx],
            self.cert2[idx],
        )

    def to(self, device: torch.device | str) -> SpatialIndex:
        """Copy on `device`."""
        return SpatialIndex(
            self.cell_size,
            self.nx,
            self.ny,
            self.packed.to(device),
            self.cell_boxes.to(device),
            self.cert.to(device),
            self.cell_boxes2.to(device),
            self.cert2.to(device),
        )


def auto_k(valid: Tensor, extent: Tensor, reach: float = 5.0) -> int:
    """Boxes per cell for the densest world: enough to cover a disc of radius `reach` [m]
    (scan range 4 m + cell half-diagonal + box size) at the mean box density,
    K ~ density * pi * reach^2, rounded up to a multiple of 16, within [16, 64]."""
    density = (valid.sum(-1).float() / extent.prod(-1).clamp(min=1.0)).max().item()
    k = 16 * math.ceil(density * math.pi * reach * reach / 16)
    return int(min(max(k, 16), 64))


def build_index(
    boxes: Tensor, valid: Tensor, extent: Tensor, cell_size: float = 1.0, k: int | None = None
) -> SpatialIndex:
    """Build the index of W worlds.

    Args:
        boxes: (W, B, 5) boxes (cx, cy, hx, hy, yaw).
        valid: (W, B) bool.
        extent: (W, 2) world sizes [m].
        cell_size: grid pitch [m].
        k: boxes per cell (default `auto_k`); capped at B.
    Returns:
        the SpatialIndex.
    """
    W, B = valid.shape
    device = boxes.device
    packed = pack_boxes(boxes.float(), valid)
    nx = max(1, math.ceil(float(extent[:, 0].max()) / cell_size))
    ny = max(1, math.ceil(float(extent[:, 1].max()) / cell_size))
    if k is None:
        k = auto_k(valid, extent)
    k = max(1, min(k, B))
    cells = torch.arange(nx * ny, device=device)
    ix = (cells % nx).float()
    iy = torch.div(cells, nx, rounding_mode="floor").float()
    px = ((ix + 0.5) * cell_size)[:, None]  # (G, 1)
    py = ((iy + 0.5) * cell_size)[:, None]
    k2 = max(k, min(B, 4 * k))
    cell_boxes = torch.empty(W, nx * ny, k, dtype=torch.int32, device=device)
    cert = torch.empty(W, nx * ny, dtype=torch.float32, device=device)
    cell_boxes2 = torch.empty(W, nx * ny, k2, dtype=torch.int32, device=device)
    cert2 = torch.empty(W, nx * ny, dtype=torch.float32, device=device)
    chunk = max(1, _BUILD_CHUNK // max(1, nx * ny * B))
    for w0 in range(0, W, chunk):  # chunked over worlds at build time only (bounded memory)
        w1 = min(W, w0 + chunk)
        dist = point_box_distance(px[None], py[None], packed[w0:w1, None, :B])  # (w, G, B)
        dist = torch.where(valid[w0:w1, None, :], dist, torch.full_like(dist, math.inf))
        kk = min(k2 + 1, B)
        vals, idx = torch.topk(dist, kk, dim=-1, largest=False, sorted=True)
        for lists, certs, n in ((cell_boxes, cert, k), (cell_boxes2, cert2, k2)):
            listed = torch.where(torch.isinf(vals[..., :n]), torch.full_like(idx[..., :n], B), idx[..., :n])
            lists[w0:w1] = listed.to(torch.int32)
            certs[w0:w1] = vals[..., n] - _CERT_EPS if kk > n else math.inf
    return SpatialIndex(cell_size, nx, ny, packed, cell_boxes, cert, cell_boxes2, cert2)
