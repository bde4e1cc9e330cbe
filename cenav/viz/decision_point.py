"""The decision point (paper Fig. 4, fig:vis): robots launched at one obstacle split in two.

100 robots start side by side in front of a single box with the goal straight behind it.
Driven by an expert (closed loop, ideal kinematics), they pass the obstacle on the left or on
the right. At the decision point (each robot's first pose within `decision_distance` of the
obstacle's front face) the expert's v_ref samples form two clusters in velocity space
(vx, vy, vyaw); a refiner's v_final for the same states keeps the two modes. A regression
expert gives one blob instead.

Everything is batched over robots (num_envs = num_robots); only the time loop is Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from cenav.models.expert import action_scale
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE
from cenav.world.walls import boundary_walls
from cenav.world.world import World

__all__ = [
    "DecisionPoint",
    "DecisionPointParams",
    "Sampler",
    "body_state",
    "decision_point",
    "decision_point_starts",
    "decision_point_world",
    "format_centres",
    "frame_camera",
    "panel_bounds",
    "two_means",
    "velocity_panel_origins",
]

VELOCITY_SCALE = 2.5  # [m per m/s or rad/s] size of the viewer's velocity-space panels

# sampler(scan (E,144), state (E,7), n) -> (E, n, 3) commands [m/s, m/s, rad/s]
Sampler = Callable[[Tensor, Tensor, int], Tensor]
# refiner(scan (E,144), state (E,7)) -> (E, 3) commands
Refiner = Callable[[Tensor, Tensor], Tensor]


@dataclass(frozen=True)
class DecisionPointParams:
    """Scene of Fig. 4: one obstacle between a line of robots and their common goal."""

    num_robots: int = 100  # paper Fig. 4: 100 robots
    extent: tuple[float, float] = (14.0, 10.0)  # [m] world size (x, y)
    obstacle: tuple[float, float, float, float] = (7.0, 5.0, 0.5, 1.0)  # cx, cy, hx, hy [m]
    start_x: float = 2.0  # [m]
    start_spread: float = 0.6  # [m] starts uniform in cy +- spread/2
    goal_x: float = 12.0  # [m] goal at (goal_x, cy)
    decision_distance: float = 1.6  # [m] distance ahead of the obstacle face
    steps: int = 90  # control steps of the rollout (9 s at 0.1 s)
    dt: float = 0.1  # [s] SimParams.dt
    samples_per_robot: int = 20  # v_ref samples drawn per robot at the decision point
    seed: int = 0


@dataclass(frozen=True)
class DecisionPoint:
    """Result of one decision-point experiment (numpy, ready to draw).

    Attributes:
        poses: (N, T+1, 3) robot poses x, y [m], yaw [rad] over the rollout.
        side: (N,) +1 passed left of the obstacle (final y > cy), -1 right.
        decision_pose: (N, 3) pose of each robot at its decision point.
        v_ref: (N * S, 3) expert samples at the decision states (vx, vy, vyaw).
        v_ref_labels: (N * S,) cluster 0 ("left", larger vyaw) or 1 ("right").
        weights: (2,) fraction of v_ref samples in each cluster.
        separation: Ashman's D of the two clusters along their axis (> 2: well separated).
        centres: (2, 3) cluster centres of v_ref.
        v_final: (N, 3) refiner commands at the same states, or None without a refiner.
        v_final_labels: (N,) nearest v_ref centre of each v_final, or None.
    """

    poses: np.ndarray
    side: np.ndarray
    decision_pose: np.ndarray
    v_ref: np.ndarray
    v_ref_labels: np.ndarray
    weights: np.ndarray
    separation: float
    centres: np.ndarray
    v_final: np.ndarray | None
    v_final_labels: np.ndarray | None


def decision_point_world(params: DecisionPointParams = DecisionPointParams()) -> World:
    """One world: the obstacle box plus the four boundary walls."""
    ex, ey = params.extent
    cx, cy, hx, hy = params.obstacle
    boxes = np.concatenate([np.array([[cx, cy, hx, hy, 0.0]]), boundary_walls(ex, ey)], axis=0)
    return World(
        boxes=torch.as_tensor(boxes, dtype=torch.float32)[None],
        valid=torch.ones(1, len(boxes), dtype=torch.bool),
        extent=torch.tensor([[ex, ey]], dtype=torch.float32),
    )


def decision_point_starts(params: DecisionPointParams = DecisionPointParams()) -> tuple[Tensor, Tensor, Tensor]:
    """Starts (N, 2) spread evenly across the obstacle's axis, yaw (N,) = 0 (facing the
    obstacle), goals (N, 2) = (goal_x, cy)."""
    n = params.num_robots
    cy = params.obstacle[1]
    y = cy + params.start_spread * (torch.linspace(0.0, 1.0, n) - 0.5)
    start = torch.stack([torch.full((n,), params.start_x), y], dim=1)
    goal = torch.tensor([[params.goal_x, cy]]).expand(n, 2).clone()
    return start, torch.zeros(n), goal


def body_state(pose: Tensor, velocity: Tensor, goal: Tensor) -> Tensor:
    """Observation state (E, 7) (cenav.sim.observation): unit goal direction in the body
    frame (gx, gy, 0), velocity (vx, vy, vyaw), goal distance.

    g_body = R(-yaw) (goal - p);  state = (g_body / |g_body|, 0, v, |g_body|)
    """
    d = goal - pose[:, :2]
    c, s = torch.cos(pose[:, 2]), torch.sin(pose[:, 2])
    gx = c * d[:, 0] + s * d[:, 1]
    gy = -s * d[:, 0] + c * d[:, 1]
    dist = torch.sqrt(gx * gx + gy * gy).clamp_min(1e-6)
    zero = torch.zeros_like(gx)
    return torch.stack([gx / dist, gy / dist, zero, velocity[:, 0], velocity[:, 1], velocity[:, 2], dist], dim=1)


def _integrate(pose: Tensor, v: Tensor, dt: float) -> Tensor:
    """Ideal body-velocity kinematics: x += (cos*vx - sin*vy) dt, y += (sin*vx + cos*vy) dt,
    yaw += vyaw dt (the contract's NavSim integration)."""
    c, s = torch.cos(pose[:, 2]), torch.sin(pose[:, 2])
    x = pose[:, 0] + (c * v[:, 0] - s * v[:, 1]) * dt
    y = pose[:, 1] + (s * v[:, 0] + c * v[:, 1]) * dt
    yaw = torch.atan2(torch.sin(pose[:, 2] + v[:, 2] * dt), torch.cos(pose[:, 2] + v[:, 2] * dt))
    return torch.stack([x, y, yaw], dim=1)


def two_means(x: Tensor, iters: int = 20) -> tuple[Tensor, Tensor, float]:
    """2-means clustering of points x (M, 3) in normalised velocity space (x / V_lim).

    Initialised at the two ends of the first principal axis; cluster 0 is the one with the
    larger mean vy + vyaw (turning left). Returns labels (M,), centres (2, 3) in physical
    units and Ashman's D = sqrt(2) |m0 - m1| / sqrt(s0^2 + s1^2) of the projections on the
    axis joining the centres.
    """
    scale = action_scale(x.device)
    u = x / scale
    mean = u.mean(0)
    _, _, vh = torch.linalg.svd(u - mean, full_matrices=False)
    proj = (u - mean) @ vh[0]
    centres = torch.stack([u[proj.argmax()], u[proj.argmin()]])
    labels = torch.zeros(len(u), dtype=torch.long)
    for _ in range(iters):
        labels = torch.cdist(u, centres).argmin(1)
        for k in range(2):  # two clusters, not a loop over points
            if (labels == k).any():
                centres[k] = u[labels == k].mean(0)
    left = centres[:, 1] + centres[:, 2]
    if left[1] > left[0]:
        centres = centres.flip(0)
        labels = 1 - labels
    axis = centres[0] - centres[1]
    axis = axis / axis.norm().clamp_min(1e-9)
    p = u @ axis
    m = [p[labels == k] for k in range(2)]
    if min(len(m[0]), len(m[1])) < 2:
        sep = 0.0
    else:
        var = m[0].var() + m[1].var()
        sep = float(math.sqrt(2.0) * (m[0].mean() - m[1].mean()).abs() / var.sqrt().clamp_min(1e-9))
    return labels, centres * scale, sep


@torch.no_grad()
def decision_point(
    sampler: Sampler,
    refiner: Refiner | None = None,
    params: DecisionPointParams = DecisionPointParams(),
    world: World | None = None,
) -> DecisionPoint:
    """Run the Fig. 4 experiment with `sampler` driving the robots (one sample per step).

    Args:
        sampler: expert sampling function, e.g. `expert.sample` (E,144),(E,7),n -> (E,n,3).
        refiner: optional deployed refiner `act(scan, state) -> (E, 3)`.
        params: scene and sampling parameters.
        world: the scene (default `decision_point_world(params)`).
    """
    world = decision_point_world(params) if world is None else world
    torch.manual_seed(params.seed)
    start, yaw, goal = decision_point_starts(params)
    n = params.num_robots
    widx = torch.zeros(n, dtype=torch.long)
    pose = torch.cat([start, yaw[:, None]], dim=1)
    vel = torch.zeros(n, 3)
    alive = torch.ones(n, dtype=torch.bool)
    poses = [pose]
    for _ in range(params.steps):
        scan = world.scan(pose[:, :2], pose[:, 2], widx, NUM_RAYS, SCAN_RANGE)
        cmd = sampler(scan, body_state(pose, vel, goal), 1)[:, 0]
        cmd = torch.where(alive[:, None], cmd, torch.zeros_like(cmd))
        new = _integrate(pose, cmd, params.dt)
        hit = world.collides(new[:, :2], 0.2, widx)
        reached = (new[:, :2] - goal).norm(dim=1) < 0.3
        moved = alive & ~hit
        pose = torch.where(moved[:, None], new, pose)
        vel = torch.where(moved[:, None], cmd, torch.zeros_like(cmd))
        alive = alive & ~hit & ~reached
        poses.append(pose)
    traj = torch.stack(poses, dim=1)  # (N, T+1, 3)

    # decision step: first step with x >= face - decision_distance (last step if never)
    cx, cy, hx, _ = params.obstacle
    crossed = traj[:, :, 0] >= cx - hx - params.decision_distance
    first = torch.where(crossed.any(1), crossed.float().argmax(1), torch.full((n,), traj.shape[1] - 1))
    dpose = traj[torch.arange(n), first]
    # velocity at the decision step = displacement to the next pose, in the body frame
    nxt = traj[torch.arange(n), (first + 1).clamp_max(traj.shape[1] - 1)]
    dv = (nxt[:, :2] - dpose[:, :2]) / params.dt
    c, s = torch.cos(dpose[:, 2]), torch.sin(dpose[:, 2])
    dvel = torch.stack([c * dv[:, 0] + s * dv[:, 1], -s * dv[:, 0] + c * dv[:, 1],
                        (nxt[:, 2] - dpose[:, 2]) / params.dt], dim=1)
    scan = world.scan(dpose[:, :2], dpose[:, 2], widx, NUM_RAYS, SCAN_RANGE)
    state = body_state(dpose, dvel, goal)
    v_ref = sampler(scan, state, params.samples_per_robot).reshape(-1, 3)
    labels, centres, sep = two_means(v_ref)
    weights = torch.stack([(labels == k).float().mean() for k in range(2)])

    v_final = v_final_labels = None
    if refiner is not None:
        vf = refiner(scan, state).reshape(n, 3)
        scale = action_scale()
        v_final_labels = torch.cdist(vf / scale, centres / scale).argmin(1).numpy()
        v_final = vf.numpy()
    side = torch.where(traj[:, -1, 1] >= cy, 1, -1)
    return DecisionPoint(
        poses=traj.numpy(), side=side.numpy(), decision_pose=dpose.numpy(),
        v_ref=v_ref.numpy(), v_ref_labels=labels.numpy(), weights=weights.numpy(),
        separation=sep, centres=centres.numpy(), v_final=v_final, v_final_labels=v_final_labels,
    )


# ---- drawing helpers of the viewer (numpy only) -------------------------------------------


def format_centres(centres: np.ndarray) -> str:
    """Cluster centres (2, 3) as text with 2 decimals: "left (+1.06, +0.05, +0.15),
    right (+1.05, -0.01, -0.18)" (vx [m/s], vy [m/s], vyaw [rad/s])."""
    def one(c: np.ndarray) -> str:
        return "(" + ", ".join(f"{float(v):+.2f}" for v in c) + ")"

    c = np.asarray(centres, np.float64).reshape(2, 3)
    return f"left {one(c[0])}, right {one(c[1])}"


def velocity_panel_origins(
    extent: tuple[float, float], limits: np.ndarray, scale: float = VELOCITY_SCALE, gap: float = 1.0
) -> np.ndarray:
    """Origins (2, 3) of the v_ref and v_final panels [m]: beside the world (x > l_x), one
    above the other in y, far enough apart that their clouds cannot overlap.

    A panel draws command v at origin + scale * v, so it spans origin ± scale * limits;
    the panels sit `gap` [m] from the world and from each other, and above the floor.
    """
    ex, ey = (float(v) for v in extent)
    half = scale * np.asarray(limits, np.float64).reshape(3)  # (3,) half-size of a panel
    x = ex + gap + half[0]
    dy = half[1] + 0.5 * gap
    z = half[2] + 0.5 * gap
    return np.array([[x, 0.5 * ey + dy, z], [x, 0.5 * ey - dy, z]])


def panel_bounds(origin: np.ndarray, limits: np.ndarray, scale: float = VELOCITY_SCALE) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (lo, hi) [m] that a panel's cloud fills at most."""
    half = scale * np.asarray(limits, np.float64).reshape(3)
    o = np.asarray(origin, np.float64).reshape(3)
    return o - half, o + half


def frame_camera(
    lo: np.ndarray, hi: np.ndarray, fov: float, direction: tuple[float, float, float] = (0.0, -1.0, 1.2),
    margin: float = 1.1,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera (position, look_at) [m] that sees the whole box [lo, hi] from `direction`.

    The box's bounding sphere (centre c, radius r) fits a cone of half-angle fov / 2 at
    distance d = margin * r / sin(fov / 2); `fov` is the smaller field of view [rad].
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    u = np.asarray(direction, np.float64)
    u = u / np.linalg.norm(u)
    distance = margin * radius / math.sin(0.5 * fov)
    return centre + distance * u, centre
