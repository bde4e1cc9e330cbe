"""Independent float64 references for the world queries (segment geometry, numpy)."""

from __future__ import annotations

import numpy as np


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """(B, 5) boxes -> (B, 4, 2) corners, counter-clockwise, float64."""
    b = boxes.astype(np.float64)
    c, s = np.cos(b[:, 4]), np.sin(b[:, 4])
    sx = np.array([1, -1, -1, 1])
    sy = np.array([1, 1, -1, -1])
    lx = sx[None] * b[:, 2:3]
    ly = sy[None] * b[:, 3:4]
    x = b[:, :1] + c[:, None] * lx - s[:, None] * ly
    y = b[:, 1:2] + s[:, None] * lx + c[:, None] * ly
    return np.stack([x, y], -1)


def inside_boxes(p: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, 2) points x (B, 5) boxes -> (N, B) bool, point inside or on the box."""
    b = boxes.astype(np.float64)
    dx = p[:, None, 0] - b[None, :, 0]
    dy = p[:, None, 1] - b[None, :, 1]
    c, s = np.cos(b[:, 4]), np.sin(b[:, 4])
    lx = dx * c + dy * s
    ly = -dx * s + dy * c
    return (np.abs(lx) <= b[:, 2]) & (np.abs(ly) <= b[:, 3])


def reference_ray_cast(o: np.ndarray, d: np.ndarray, boxes: np.ndarray, max_range: float) -> np.ndarray:
    """Independent reference: rays (N, 2) origins, (N, 2) unit dirs against the 4 edge
    segments of every box (float64 segment intersection); 0 from inside; clipped."""
    corners = box_corners(boxes)  # (B, 4, 2)
    a = corners
    e = np.roll(corners, -1, axis=1) - corners  # edge vectors
    out = np.full(len(o), max_range)
    for i in range(0, len(o), 256):  # chunks of rays (memory)
        oo, dd = o[i : i + 256, None, None], d[i : i + 256, None, None]
        # solve o + t d = a + u e
        cross = dd[..., 0] * e[..., 1] - dd[..., 1] * e[..., 0]
        w = a - oo
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / cross
            u = (w[..., 0] * dd[..., 1] - w[..., 1] * dd[..., 0]) / cross
        hit = (np.abs(cross) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
        t = np.where(hit, t, np.inf).min(axis=(1, 2))
        inside = inside_boxes(o[i : i + 256], boxes).any(1)
        out[i : i + 256] = np.minimum(np.where(inside, 0.0, t), max_range)
    return out


def reference_clearance(p: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Independent reference: distance from points (N, 2) to the edge segments of boxes,
    0 inside; float64."""
    corners = box_corners(boxes)
    a = corners[None]
    e = (np.roll(corners, -1, axis=1) - corners)[None]
    q = p[:, None, None, :]
    u = np.clip(((q - a) * e).sum(-1) / (e * e).sum(-1), 0, 1)
    d = np.linalg.norm(q - (a + u[..., None] * e), axis=-1).min(axis=(1, 2))
    return np.where(inside_boxes(p, boxes).any(1), 0.0, d)
