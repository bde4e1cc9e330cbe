"""Scene geometry for the viser viewer: worlds, trajectories, robots and LiDAR rays as arrays.

Everything here is batched numpy (no loop over boxes, robots or rays) so a 500-box world or
100 trajectories of 600 steps go to the browser as a handful of messages: one batched mesh
for all boxes, one line-segment node for all trajectories, one batched mesh for all robots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from cenav.world.world import World

__all__ = [
    "OUTCOME_COLORS",
    "SceneStyle",
    "add_world",
    "box_instances",
    "outcome_colors",
    "ray_segments",
    "robot_instances",
    "trajectory_segments",
    "unit_box_mesh",
    "view_bounds",
    "yaw_quaternions",
]

# RGB per Outcome value: running grey, success green, collision red, timeout orange.
OUTCOME_COLORS = np.array(
    [[150, 150, 150], [22, 163, 74], [220, 38, 38], [245, 140, 20]], dtype=np.uint8
)


@dataclass(frozen=True)
class SceneStyle:
    """How worlds and rollouts are drawn."""

    obstacle_height: float = 0.8  # [m] extrusion of the 2-D boxes
    obstacle_color: tuple[int, int, int] = (120, 130, 150)
    robot_height: float = 0.3  # [m]
    trajectory_z: float = 0.02  # [m] lift of the paths above the floor
    trajectory_thickness: float = 0.03  # [m]
    ray_thickness: float = 0.01  # [m]
    ray_z: float = 0.15  # [m] LiDAR height
    goal_size: float = 0.12  # [m] goal marker point size


def unit_box_mesh() -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned unit cube centred at the origin: vertices (8, 3), faces (12, 3)."""
    v = np.array(
        [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)],
        dtype=np.float32,
    )
    # vertex index = 4*ix + 2*iy + iz; two outward-facing triangles per face
    f = np.array(
        [
            [0, 1, 3], [0, 3, 2],  # -x
            [4, 6, 7], [4, 7, 5],  # +x
            [0, 4, 5], [0, 5, 1],  # -y
            [2, 3, 7], [2, 7, 6],  # +y
            [0, 2, 6], [0, 6, 4],  # -z
            [1, 5, 7], [1, 7, 3],  # +z
        ],
        dtype=np.uint32,
    )
    return v, f


def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(N,) yaw [rad] about +z -> (N, 4) quaternions wxyz = (cos(yaw/2), 0, 0, sin(yaw/2))."""
    half = 0.5 * np.asarray(yaw, dtype=np.float32)
    q = np.zeros((*half.shape, 4), dtype=np.float32)
    q[..., 0] = np.cos(half)
    q[..., 3] = np.sin(half)
    return q


def box_instances(
    boxes: np.ndarray, valid: np.ndarray, height: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Instance transforms of a unit cube for the valid boxes of one world.

    Args:
        boxes: (B, 5) cx, cy, hx, hy [m], yaw [rad] (World.boxes[w]).
        valid: (B,) bool.
        height: extrusion height [m].

    Returns:
        positions (K, 3) = (cx, cy, h/2), wxyzs (K, 4), scales (K, 3) = (2 hx, 2 hy, h),
        K = number of valid boxes.
    """
    b = np.asarray(boxes, dtype=np.float32)[np.asarray(valid, dtype=bool)]
    pos = np.stack([b[:, 0], b[:, 1], np.full(len(b), 0.5 * height, np.float32)], axis=1)
    scales = np.stack([2 * b[:, 2], 2 * b[:, 3], np.full(len(b), height, np.float32)], axis=1)
    return pos, yaw_quaternions(b[:, 4]), scales


def trajectory_segments(
    poses: np.ndarray, lengths: np.ndarray, z: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive-pose line segments of N paths, cut at each path's length.

    Args:
        poses: (N, T, >=2) x, y [m] per step (extra columns such as yaw are ignored).
        lengths: (N,) number of valid steps of each path (<= T).
        z: height of the segments [m].

    Returns:
        segments (S, 2, 3) and owner (S,) path index of each segment, S = sum(max(len-1, 0)).
    """
    p = np.asarray(poses, dtype=np.float32)[..., :2]
    n, t = p.shape[:2]
    start = p[:, :-1]  # (N, T-1, 2)
    end = p[:, 1:]
    # segment k of path i is drawn when k + 1 < length_i
    keep = np.arange(t - 1)[None, :] + 1 < np.asarray(lengths)[:, None]
    owner = np.broadcast_to(np.arange(n)[:, None], (n, t - 1))[keep]
    seg = np.stack([start[keep], end[keep]], axis=1)  # (S, 2, 2)
    seg3 = np.concatenate([seg, np.full((*seg.shape[:2], 1), z, np.float32)], axis=2)
    return seg3, owner


def outcome_colors(outcomes: np.ndarray) -> np.ndarray:
    """(N,) Outcome codes -> (N, 3) uint8 colours (success green, collision red, timeout orange)."""
    codes = np.clip(np.asarray(outcomes, dtype=np.int64), 0, len(OUTCOME_COLORS) - 1)
    return OUTCOME_COLORS[codes]


def robot_instances(pose: np.ndarray, radius: float, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Instance transforms of a unit cube for N robots at poses (N, 3) = (x, y, yaw).

    The body is a (2r x 1.2r x h) box so its heading is visible. Returns positions (N, 3),
    wxyzs (N, 4), scales (N, 3).
    """
    p = np.asarray(pose, dtype=np.float32)
    n = len(p)
    pos = np.stack([p[:, 0], p[:, 1], np.full(n, 0.5 * height, np.float32)], axis=1)
    scales = np.tile(np.array([[2 * radius, 1.2 * radius, height]], np.float32), (n, 1))
    return pos, yaw_quaternions(p[:, 2]), scales


def ray_segments(pose: np.ndarray, scan: np.ndarray, z: float = 0.15) -> np.ndarray:
    """LiDAR rays of one robot as segments (R, 2, 3).

    Ray i leaves the centre at world angle yaw + 2*pi*i/R (observation contract) and ends
    at distance scan[i]: end = (x + d cos(a), y + d sin(a)).
    """
    x, y, yaw = (float(v) for v in pose[:3])
    d = np.asarray(scan, dtype=np.float32)
    a = yaw + 2 * np.pi * np.arange(len(d), dtype=np.float32) / len(d)
    start = np.tile(np.array([[x, y, z]], np.float32), (len(d), 1))
    end = np.stack([x + d * np.cos(a), y + d * np.sin(a), np.full(len(d), z, np.float32)], axis=1)
    return np.stack([start, end], axis=1)


def view_bounds(xy: np.ndarray, margin: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi), each (3,) [m], that frames the floor points `xy` (M, 2) [m]:
    lo = (min x - margin, min y - margin, 0), hi = (max x + margin, max y + margin, height)."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if not len(xy):
        xy = np.zeros((1, 2))
    lo = np.append(xy.min(0) - margin, 0.0)
    hi = np.append(xy.max(0) + margin, height)
    return lo, hi


def add_world(
    scene: viser.SceneApi,
    world: World,
    w: int = 0,
    prefix: str = "/world",
    style: SceneStyle = SceneStyle(),
) -> list[str]:
    """Add world `w` of `world` under `prefix`: floor grid and all obstacles as one batched mesh.

    Returns the node names added (`{prefix}/floor`, `{prefix}/obstacles`).
    """
    ex, ey = (float(v) for v in world.extent[w].cpu())
    scene.add_grid(
        f"{prefix}/floor",
        width=ex,
        height=ey,
        cell_size=1.0,
        section_size=5.0,
        position=(0.5 * ex, 0.5 * ey, 0.0),
        plane_color=(245, 245, 245),
        plane_opacity=0.6,
    )
    pos, wxyz, scales = box_instances(
        world.boxes[w].cpu().numpy(), world.valid[w].cpu().numpy(), style.obstacle_height
    )
    v, f = unit_box_mesh()
    if len(pos):
        scene.add_batched_meshes_simple(
            f"{prefix}/obstacles",
            vertices=v,
            faces=f,
            batched_wxyzs=wxyz,
            batched_positions=pos,
            batched_scales=scales,
            batched_colors=style.obstacle_color,
            lod="off",
            flat_shading=True,
        )
    return [f"{prefix}/floor", f"{prefix}/obstacles"]
