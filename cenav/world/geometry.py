"""Exact ray–box and point–box geometry for oriented boxes (batched, broadcasting).

A box is stored in the packed form used by the spatial index: (cx, cy, cos(yaw), sin(yaw),
hx, hy) — centre [m], orientation, half-sizes [m]. Every function broadcasts over leading
dimensions, so the same code serves the fast per-cell kernel and the brute-force reference.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["FAR", "line_box_distances", "pack_boxes", "point_box_distance", "ray_box_distance", "slab_interval"]

# Position of the dummy box used for padding: far outside any world [m].
FAR = 1.0e6
# Directions with |d| below this are treated as parallel to a slab (avoids 1/0).
_TINY = 1.0e-9


def pack_boxes(boxes: Tensor, valid: Tensor) -> Tensor:
    """Pack (..., B, 5) boxes (cx, cy, hx, hy, yaw) into (..., B + 1, 6) rows
    (cx, cy, cos yaw, sin yaw, hx, hy); invalid rows and the appended row B become a
    zero-size dummy box at (FAR, FAR) that no ray within range can reach."""
    cx, cy, hx, hy, yaw = boxes.unbind(-1)
    packed = torch.stack([cx, cy, torch.cos(yaw), torch.sin(yaw), hx, hy], dim=-1)
    dummy = torch.tensor([FAR, FAR, 1.0, 0.0, 0.0, 0.0], dtype=packed.dtype, device=packed.device)
    packed = torch.where(valid[..., None], packed, dummy)
    pad = dummy.expand(*packed.shape[:-2], 1, 6)
    return torch.cat([packed, pad], dim=-2)


def point_box_distance(px: Tensor, py: Tensor, box: Tensor) -> Tensor:
    """Euclidean distance from points to the surface of oriented boxes, 0 inside.

    With p' = R(yaw)^T (p - c) the point in the box frame and q = |p'| - h,
    d = ||max(q, 0)||  (the exterior part of the box signed-distance function).

    Args:
        px, py: point coordinates [m], broadcastable against box[..., 0].
        box: (..., 6) packed boxes (cx, cy, cos, sin, hx, hy).
    Returns:
        distances [m], the broadcast shape of px and box[..., 0].
    """
    cx, cy, c, s, hx, hy = box.unbind(-1)
    dx = px - cx
    dy = py - cy
    qx = torch.clamp((dx * c + dy * s).abs() - hx, min=0.0)
    qy = torch.clamp((dy * c - dx * s).abs() - hy, min=0.0)
    return torch.sqrt(qx * qx + qy * qy)


def slab_interval(ox: Tensor, oy: Tensor, dx: Tensor, dy: Tensor, box: Tensor) -> tuple[Tensor, Tensor]:
    """Parameter interval [t_near, t_far] in which the line o + t d lies inside a box.

    Slab method in the box frame (p' = R^T (p - c), u = R^T d):
        t_near = max_a (-p'_a - h_a) / u_a,  t_far = min_a (-p'_a + h_a) / u_a
    written with 1/u and |1/u| so both slabs need one division each; |u_a| is floored at a
    tiny value (a ray parallel to a slab). All inputs broadcast; `box` is (..., 6) packed
    (cx, cy, cos, sin, hx, hy). The line misses the box when t_near > t_far.
    """
    cx, cy, c, s, hx, hy = box.unbind(-1)
    rx = ox - cx
    ry = oy - cy
    lx = rx * c + ry * s
    ly = ry * c - rx * s
    ux = dx * c + dy * s
    uy = dy * c - dx * s
    ux = torch.where(ux.abs() < _TINY, torch.full_like(ux, _TINY), ux)
    uy = torch.where(uy.abs() < _TINY, torch.full_like(uy, _TINY), uy)
    ix = 1.0 / ux
    iy = 1.0 / uy
    mx = -lx * ix
    my = -ly * iy
    ex = hx * ix.abs()
    ey = hy * iy.abs()
    return torch.maximum(mx - ex, my - ey), torch.minimum(mx + ex, my + ey)


def ray_box_distance(
    ox: Tensor, oy: Tensor, dx: Tensor, dy: Tensor, box: Tensor, max_range: float
) -> Tensor:
    """Distance along unit rays to the first intersection with oriented boxes (slab method).

    In the box frame the ray is o' + t d'. Per axis a, the slab |o'_a + t d'_a| <= h_a is
    the interval t in [-o'_a/d'_a - h_a/|d'_a|, -o'_a/d'_a + h_a/|d'_a|]; the ray hits
    where t_near = max_a(lower) <= t_far = min_a(upper) and t_far >= 0. The hit distance is
    max(t_near, 0) (0 when the origin is inside the box); a miss returns `max_range`.

    Args:
        ox, oy: ray origins [m]; dx, dy: unit ray directions; all broadcastable against
            box[..., 0].
        box: (..., 6) packed boxes.
        max_range: value returned for a miss [m].
    Returns:
        hit distances [m], clipped to max_range, in the broadcast shape.
    """
    t_near, t_far = slab_interval(ox, oy, dx, dy, box)
    t_hit = torch.clamp(t_near, min=0.0)
    hit = t_far >= t_hit
    return torch.where(hit, torch.clamp(t_hit, max=max_range), torch.full_like(t_hit, max_range))


def line_box_distances(
    ox: Tensor, oy: Tensor, dx: Tensor, dy: Tensor, box: Tensor, max_range: float
) -> tuple[Tensor, Tensor]:
    """Hit distances of the two opposite rays o + t d (t >= 0) and o - t d along one line.

    The slab interval [t_near, t_far] of the line (see `ray_box_distance`) serves both:
    forward hit max(t_near, 0) when t_far >= max(t_near, 0); backward hit max(-t_far, 0)
    when -t_near >= max(-t_far, 0). Misses return max_range; both are clipped to it.

    Returns:
        (forward, backward) distances [m], each in the broadcast shape.
    """
    t_near, t_far = slab_interval(ox, oy, dx, dy, box)
    f_hit = torch.clamp(t_near, min=0.0)
    b_hit = torch.clamp(-t_far, min=0.0)
    big = torch.full_like(t_near, max_range)
    fwd = torch.where(t_far >= f_hit, torch.clamp(f_hit, max=max_range), big)
    bwd = torch.where(-t_near >= b_hit, torch.clamp(b_hit, max=max_range), big)
    return fwd, bwd
