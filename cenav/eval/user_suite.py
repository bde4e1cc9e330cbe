"""User suites: a user's own world file and start–goal pairs as a `Suite`.

`load_user_suite(world_file, pairs_file, radius, resolution)` reads a box file or an
occupancy grid (`cenav.world.io.load_world`) and a pairs file, computes ℓ_i itself with
`cenav.world.paths.shortest_path_lengths` for the evaluated robot's radius, and refuses,
naming each one (index and coordinates), every pair whose start or goal lies outside the
world or inside an obstacle, or that has no collision-free path. The result is an ordinary
one-level `Suite`, so `cenav.eval.runner.evaluate` runs it like a built-in suite.

Pairs file (JSON): a list of {"start": [x, y], "goal": [x, y], "yaw": θ} [m, m, rad];
"yaw" is optional (default: facing the goal).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.eval.suite import Suite, suite_checksum
from cenav.world.paths import shortest_path_lengths
from cenav.world.world import World

__all__ = ["MAX_PAIRS", "USER_SUITE_VERSION", "check_placement", "load_pairs", "load_user_suite", "parse_pairs", "suite_from_world"]

MAX_PAIRS = 10_000  # a user suite runs in one batch by default; more pairs need --num-envs
USER_SUITE_VERSION = 1
_SHOWN = 10  # refused pairs named in one error message


def parse_pairs(data: Any, source: str = "pairs") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start (N, 2), goal (N, 2) [m] and yaw (N,) [rad] float32 from the parsed pairs JSON
    (see the module docstring). ConfigError naming the pair and field otherwise."""
    if not isinstance(data, list) or not data:
        raise ConfigError(f"{source}: must be a non-empty JSON list of {{\"start\": [x, y], \"goal\": [x, y]}}")
    if len(data) > MAX_PAIRS:
        raise ConfigError(f"{source}: {len(data)} pairs; at most {MAX_PAIRS}")
    start, goal, yaw = np.zeros((len(data), 2)), np.zeros((len(data), 2)), np.zeros(len(data))
    for i, pair in enumerate(data):  # parsing user input, once
        if not isinstance(pair, dict) or set(pair) - {"start", "goal", "yaw"} or not {"start", "goal"} <= set(pair):
            raise ConfigError(f"{source}: pair {i} must be an object with 'start', 'goal' and optional 'yaw'")
        for key, out in (("start", start), ("goal", goal)):
            xy = pair[key]
            if (not isinstance(xy, list) or len(xy) != 2
                    or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in xy)):
                raise ConfigError(f"{source}: pair {i} '{key}' must be two finite numbers [x, y], got {xy!r}")
            out[i] = xy
        d = goal[i] - start[i]
        theta = pair.get("yaw", math.atan2(d[1], d[0]))
        if isinstance(theta, bool) or not isinstance(theta, int | float) or not math.isfinite(theta):
            raise ConfigError(f"{source}: pair {i} 'yaw' must be a finite number [rad], got {theta!r}")
        yaw[i] = theta
    return start.astype(np.float32), goal.astype(np.float32), yaw.astype(np.float32)


def load_pairs(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`parse_pairs` of a JSON file; ConfigError if it cannot be read or parsed."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"cannot read pairs file {path}: {exc}") from exc
    return parse_pairs(data, str(path))


def _xy(p: np.ndarray) -> str:
    return f"({float(p[0]):.2f}, {float(p[1]):.2f})"


def _refuse(count: int, bad: list[str], radius: float) -> ConfigError:
    shown = "; ".join(bad[:_SHOWN]) + (f"; and {len(bad) - _SHOWN} more" if len(bad) > _SHOWN else "")
    return ConfigError(f"{count} start-goal pair(s) refused for a robot of radius {radius:.2f} m: {shown}")


def _placement(world: World, start: np.ndarray, goal: np.ndarray, radius: float) -> tuple[np.ndarray, dict[int, list[str]]]:
    """(ok (N,) bool, {pair index: reasons}) for start and goal (N, 2) [m] of world 0: a
    start or goal outside [0, x] x [0, y], or whose disc of `radius` touches a box."""
    n = start.shape[0]
    extent = world.extent[0].cpu().numpy().astype(np.float64)
    points = np.concatenate([start, goal])  # (2N, 2)
    outside = ((points < 0) | (points > extent)).any(1)
    blocked = world.collides(torch.from_numpy(points).to(world.boxes.device), radius,
                             torch.zeros(2 * n, dtype=torch.long, device=world.boxes.device)).cpu().numpy()
    ex, ey = extent
    reasons: dict[int, list[str]] = {}
    for k in np.flatnonzero(outside | blocked):  # the refused points only, to name them
        i, label = (int(k), "start") if k < n else (int(k) - n, "goal")
        where = (f"lies outside the world [0, {ex:g}] x [0, {ey:g}]" if outside[k] else "is inside an obstacle")
        reasons.setdefault(i, []).append(f"pair {i}: {label} {_xy(points[k])} {where}")
    return ~(outside | blocked).reshape(2, n).any(0), reasons


def check_placement(world: World, start: np.ndarray, goal: np.ndarray, radius: float) -> None:
    """Raise ConfigError, naming each pair as `suite_from_world` does, whose start or goal
    (N, 2) [m] lies outside world 0 or inside an obstacle for a disc of `radius` [m]: the
    checks of `suite_from_world` without the shortest paths, quick enough for the API."""
    ok, reasons = _placement(world, np.asarray(start, np.float32).reshape(-1, 2),
                             np.asarray(goal, np.float32).reshape(-1, 2), radius)
    if reasons:
        raise _refuse(int((~ok).sum()), [r for i in sorted(reasons) for r in reasons[i]], radius)


def suite_from_world(
    world: World,
    start: np.ndarray,
    goal: np.ndarray,
    radius: float,
    yaw: np.ndarray | None = None,
    name: str = "user",
) -> Suite:
    """A one-level Suite of world 0 of `world` with the given pairs, ℓ_i computed for a
    disc of `radius` [m].

    Args:
        world: a World with W = 1 (e.g. `cenav.world.io.load_world`).
        start, goal: (N, 2) [m]; yaw: (N,) start headings [rad] (None: facing the goal).
        radius: robot radius [m]; starts and goals must keep it from every box.
        name: the suite's name in reports.
    Raises:
        ConfigError: naming each pair (index, coordinates) outside the world, inside an
            obstacle, or without a collision-free path.
    """
    start = np.asarray(start, dtype=np.float32).reshape(-1, 2)
    goal = np.asarray(goal, dtype=np.float32).reshape(-1, 2)
    if start.shape != goal.shape or start.shape[0] == 0:
        raise ConfigError(f"need one goal per start and at least one pair, got {start.shape} and {goal.shape}")
    if yaw is None:
        d = goal.astype(np.float64) - start.astype(np.float64)
        yaw = np.arctan2(d[:, 1], d[:, 0])
    yaw = np.asarray(yaw, dtype=np.float32).reshape(-1)
    n = start.shape[0]
    extent = world.extent[0].cpu().numpy().astype(np.float64)
    ok, placement = _placement(world, start, goal, radius)
    ell = np.full(n, np.inf)
    if ok.any():
        ell[ok] = shortest_path_lengths(world, 0, start[ok], goal[ok], radius)
    bad = []
    refused = np.flatnonzero(~np.isfinite(ell))
    for i in refused:  # the refused pairs only, to name them
        bad += placement.get(int(i), [])
        if ok[i]:
            bad.append(f"pair {i}: no collision-free path from {_xy(start[i])} to {_xy(goal[i])}")
    if bad:
        raise _refuse(len(refused), bad, radius)
    valid = world.valid[0].cpu()
    boxes = world.boxes[0][valid].cpu().numpy().astype(np.float32)[None]  # (1, B, 5)
    levels = (int(boxes.shape[1]),)
    level = np.zeros(n, dtype=np.int64)
    size = float(extent.max())
    digest = suite_checksum(name, USER_SUITE_VERSION, size, levels, boxes, start, goal, yaw, level)
    own = World(torch.from_numpy(boxes), torch.ones(1, boxes.shape[1], dtype=torch.bool),
                torch.from_numpy(extent.astype(np.float32))[None])
    return Suite(name, USER_SUITE_VERSION, size, levels, boxes, start, goal, yaw, level,
                 shortest=ell.astype(np.float64), agent_radius=float(radius), checksum=digest,
                 pair_radius=float(radius), _world=[own])


def load_user_suite(
    world_file: str | Path, pairs_file: str | Path, radius: float, resolution: float | None = None
) -> Suite:
    """`suite_from_world` of a world file (.json boxes, or a .png / .npy occupancy grid of
    `resolution` [m/cell]) and a pairs file; the suite is named "user:<world file name>"."""
    from cenav.world.io import load_world

    world = load_world(world_file, resolution)
    start, goal, yaw = load_pairs(pairs_file)
    return suite_from_world(world, start, goal, radius, yaw, name=f"user:{Path(world_file).name}")
