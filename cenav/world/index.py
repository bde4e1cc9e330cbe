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

Rays get a sharper, directional tier 2 (`sector_boxes`) instead of the 4K list: per cell
and per world-frame angular sector s of width 2*pi/S, the K_s nearest boxes among those a
ray from anywhere in the cell with a direction in s can reach, certified by D_s, the
distance from p_c to the nearest such box not listed. "Can reach" is a superset test: if a
ray q + t u (|q - p_c| <= h, h the cell half-diagonal) enters box b, then p_c + t u lies
within rho_b + h of the box centre c_b (rho_b its circumradius), so u lies within
    beta_b = asin((rho_b + h) / ||c_b - p_c||)
of the bearing of c_b (all directions when ||c_b - p_c|| <= rho_b + h). An unlisted box hit
at t' has t' >= dist(p_c, b) - ||q - p_c|| >= D_s - ||q - p_c||, so a listed hit
t <= D_s - ||q - p_c|| is exact. The rays tier 1 cannot certify are the long ones (7 % in
the dense 20 m / 700-box world); a long ray competes only with the boxes in its own
direction, so K_s = 40 boxes certify 99.9 % of all rays there where the isotropic list needs
all boxes within 4.7 m (~120). The tier-1 list stays isotropic because it is shared by all
rays of an env, which keeps the main kernel vectorised (one slab interval per line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from cenav.world.geometry import pack_boxes, point_box_distance

__all__ = ["SECTORS", "SpatialIndex", "auto_k", "build_index", "sector_k"]

# Safety margin subtracted from the certificate against float32 rounding [m].
_CERT_EPS = 1.0e-4
# Upper bound of distance evaluations held in memory at once while building.
_BUILD_CHUNK = 8_000_000
# World-frame angular sectors of the scan lists (2*pi/16 = 22.5 deg each).
SECTORS = 16
# Angular slack of the reachability test [rad] (float rounding of ray angles).
_ANGLE_MARGIN = 1.0e-3
# Slack on the cell half-diagonal [m]: queries farther from their cell centre than
# h + _OFF_MARGIN (only possible outside the grid) skip the sector certificate.
OFF_MARGIN = 1.0e-4
# Range for which the sector list length is sized [m] (the paper's 4 m LiDAR).
_SECTOR_REACH = 4.0
# Quantile of per-(cell, sector) reachable-box counts the sector list length covers
# (counted on the first build chunk of worlds).
_SECTOR_QUANTILE = 0.9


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
        sector_boxes: (W, ny * nx, S, K_s) int16 (int32 for B >= 2**15), per cell and
            world-frame sector [2*pi*s/S, 2*pi*(s+1)/S) the K_s nearest boxes a ray from the
            cell in that sector can reach (dummy-padded); tier 2 of the scan.
        sector_cert: (W, ny * nx, S) float32, D_s - eps [m] (inf when all are listed).
    """

    cell_size: float
    nx: int
    ny: int
    packed: Tensor
    cell_boxes: Tensor
    cert: Tensor
    cell_boxes2: Tensor
    cert2: Tensor
    sector_boxes: Tensor
    sector_cert: Tensor

    @property
    def k(self) -> int:
        """Boxes listed per cell."""
        return int(self.cell_boxes.shape[-1])

    @property
    def sectors(self) -> int:
        """Angular sectors S of the scan lists."""
        return int(self.sector_boxes.shape[2])

    @property
    def k_sector(self) -> int:
        """Boxes listed per (cell, sector)."""
        return int(self.sector_boxes.shape[3])

    @property
    def half_diagonal(self) -> float:
        """h = cell_size / sqrt(2) [m], the largest offset of a grid point from its cell centre."""
        return self.cell_size * math.sqrt(0.5)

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
            self.sector_boxes[idx],
            self.sector_cert[idx],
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
            self.sector_boxes.to(device),
            self.sector_cert.to(device),
        )


def auto_k(valid: Tensor, extent: Tensor, reach: float = 5.0) -> int:
    """Boxes per cell for the densest world: enough to cover a disc of radius `reach` [m]
    (scan range 4 m + cell half-diagonal + box size) at the mean box density,
    K ~ density * pi * reach^2, rounded up to a multiple of 16, within [16, 64]."""
    density = (valid.sum(-1).float() / extent.prod(-1).clamp(min=1.0)).max().item()
    k = 16 * math.ceil(density * math.pi * reach * reach / 16)
    return int(min(max(k, 16), 64))


def _sector_spans(px: Tensor, py: Tensor, geom: Tensor, half_diag: float, sectors: int) -> tuple[Tensor, Tensor]:
    """Sector range in which each candidate box can be reached: (G, 1) x2, (w, G, C, 6) ->
    lo, span (w, G, C) int32.

    Box b with centre bearing phi from the cell centre, at distance d, is reachable in the
    directions [phi - beta, phi + beta], beta = asin((rho_b + h) / d) (all when d <= rho_b + h),
    widened by `_ANGLE_MARGIN`; with lo = floor((phi - beta) S / 2pi) and hi likewise, sector
    s = [s, s + 1) * 2pi/S meets it iff (s - lo) mod S <= span = hi - lo (`_in_sector`).
    """
    vx = geom[..., 0] - px
    vy = geom[..., 1] - py
    d = torch.hypot(vx, vy)
    reach = torch.hypot(geom[..., 4], geom[..., 5]) + half_diag  # rho_b + h
    beta = torch.asin((reach / d.clamp(min=1e-9)).clamp(max=1.0)) + _ANGLE_MARGIN
    phi = torch.atan2(vy, vx)
    scale = sectors / (2 * math.pi)
    lo = torch.floor((phi - beta) * scale)
    span = torch.floor((phi + beta) * scale) - lo
    span = torch.where(d <= reach, torch.full_like(span, sectors), span)  # inside: every sector
    return lo.to(torch.int32), span.to(torch.int32)


def _in_sector(lo: Tensor, span: Tensor, s: int, sectors: int) -> Tensor:
    """Whether sector s meets [lo, lo + span] (sector units, mod S; S a power of two)."""
    return torch.bitwise_and(s - lo, sectors - 1) <= span


def sector_k(counts: Tensor, num_boxes: int) -> int:
    """Sector list length K_s: the `_SECTOR_QUANTILE` quantile of the number of boxes each
    (cell, sector) can reach within `_SECTOR_REACH` + h, rounded up to a multiple of 8,
    within [8, 64] and at most B. Exactness does not depend on it (rays beyond a list's
    certificate go on to the 4K list and then to all boxes); only speed and memory do.
    counts: (...,) int."""
    flat = counts.flatten().float()
    q = float(torch.quantile(flat[: 1 << 24], _SECTOR_QUANTILE)) if flat.numel() else 0.0
    return int(min(max(8 * math.ceil(q / 8), 8), 64, num_boxes))


def build_index(
    boxes: Tensor,
    valid: Tensor,
    extent: Tensor,
    cell_size: float = 1.0,
    k: int | None = None,
    sectors: int = SECTORS,
    k_sector: int | None = None,
) -> SpatialIndex:
    """Build the index of W worlds.

    Args:
        boxes: (W, B, 5) boxes (cx, cy, hx, hy, yaw).
        valid: (W, B) bool.
        extent: (W, 2) world sizes [m].
        cell_size: grid pitch [m].
        k: boxes per cell (default `auto_k`); capped at B.
        sectors: angular sectors S of the scan lists.
        k_sector: boxes per (cell, sector) (default `sector_k` of the first build chunk of
            worlds); capped at the C = min(2K, B) nearest candidates it is drawn from.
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
    if sectors < 1 or sectors & (sectors - 1):
        raise ValueError(f"sectors must be a power of two, got {sectors}")
    cells = torch.arange(nx * ny, device=device)
    ix = (cells % nx).float()
    iy = torch.div(cells, nx, rounding_mode="floor").float()
    px = ((ix + 0.5) * cell_size)[:, None]  # (G, 1)
    py = ((iy + 0.5) * cell_size)[:, None]
    h = cell_size * math.sqrt(0.5) + OFF_MARGIN
    G = nx * ny
    k2 = max(k, min(B, 4 * k))
    list_dtype = torch.int16 if B < 2**15 else torch.int32
    cell_boxes = torch.empty(W, G, k, dtype=torch.int32, device=device)
    cert = torch.empty(W, G, dtype=torch.float32, device=device)
    cell_boxes2 = torch.empty(W, G, k2, dtype=torch.int32, device=device)
    cert2 = torch.empty(W, G, dtype=torch.float32, device=device)
    sector_boxes: Tensor | None = None
    sector_cert = torch.empty(W, G, sectors, dtype=torch.float32, device=device)
    ks = 0
    chunk = max(1, _BUILD_CHUNK // max(1, G * B))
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
        # sector lists from the C nearest candidates; the (C+1)-th bounds every other box
        C = min(k2, 2 * k)
        cand_v, cand_i = vals[..., :C], idx[..., :C]
        beyond = vals[..., C] if kk > C else torch.full_like(vals[..., 0], math.inf)
        geom = packed[torch.arange(w0, w1, device=device)[:, None, None], cand_i]  # (w, G, C, 6)
        lo, span = _sector_spans(px, py, geom, h, sectors)
        if sector_boxes is None:
            near = cand_v <= _SECTOR_REACH + h
            counts = torch.stack([(near & _in_sector(lo, span, s, sectors)).sum(-1) for s in range(sectors)], -1)
            ks = sector_k(counts, B) if k_sector is None else max(1, int(k_sector))
            ks = min(ks, C)  # lists are drawn from the C candidates
            sector_boxes = torch.empty(W, G, sectors, ks, dtype=list_dtype, device=device)
        kc = min(ks + 1, C)
        for s in range(sectors):  # build time, over the S sectors
            ds = torch.where(_in_sector(lo, span, s, sectors), cand_v, torch.full_like(cand_v, math.inf))
            sv, pos = torch.topk(ds, kc, dim=-1, largest=False, sorted=True)
            listed = torch.gather(cand_i, -1, pos[..., :ks])
            listed = torch.where(torch.isinf(sv[..., :ks]), torch.full_like(listed, B), listed)
            sector_boxes[w0:w1, :, s] = listed.to(list_dtype)
            # D_s: the (ks+1)-th reachable candidate, or the first box beyond the candidates
            d_s = torch.minimum(sv[..., ks], beyond) if kc > ks else beyond
            sector_cert[w0:w1, :, s] = d_s - _CERT_EPS
    assert sector_boxes is not None
    return SpatialIndex(cell_size, nx, ny, packed, cell_boxes, cert, cell_boxes2, cert2, sector_boxes, sector_cert)
