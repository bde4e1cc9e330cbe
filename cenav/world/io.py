"""Worlds from user files: a JSON list of boxes, or an occupancy grid (PNG image / .npy array).

Grids follow the image convention: row 0 is the top (largest y), column 0 the left
(x = 0); cell (row, col) covers x in [col, col + 1) * res, y in [H - 1 - row, H - row) * res.
Occupied cells are merged into rectangles (row runs, then identical runs of consecutive
rows), so a 400 x 400 map becomes a few hundred boxes, not 160 000. A grid world is closed
by boundary walls; a JSON world is taken as given.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cenav.errors import ConfigError
from cenav.world.walls import boundary_walls
from cenav.world.world import World

__all__ = ["MAX_WORLD_AREA_M2", "check_world_size", "grid_to_boxes", "grid_world", "load_world", "save_world", "world_document", "world_from_document"]


# The largest user world [m^2]: 100 m x 100 m. Its shortest paths (cenav.world.paths, a
# 0.05 m grid) then search 4 M cells, and its spatial index (cenav.world.index) holds 10^4
# cells of 1 m. A 10 km x 10 km world, which the API once accepted in a 200-byte body, asked
# for 4 * 10^10 path cells and 10^8 index cells (gigabytes at submission).
MAX_WORLD_AREA_M2 = 10_000.0


def check_world_size(width: float, height: float, where: str = "world") -> None:
    """ConfigError unless width x height [m] <= MAX_WORLD_AREA_M2 (docs/DESIGN.md §3)."""
    if width * height > MAX_WORLD_AREA_M2:
        from cenav.world.paths import PATH_RESOLUTION

        raise ConfigError(f"{where} is {width:g} m x {height:g} m = {width * height:,.0f} m^2; the largest "
                          f"world is {MAX_WORLD_AREA_M2:,.0f} m^2 (e.g. 100 m x 100 m): the shortest paths "
                          f"of its pairs are searched on a {PATH_RESOLUTION} m grid")


def grid_to_boxes(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """Merge the occupied cells of a (H, W) bool grid (image convention) into (N, 5) boxes
    (cx, cy, hx, hy, 0) [m] covering exactly the occupied cells."""
    H, W = occupied.shape
    pad = np.zeros((H, W + 2), dtype=np.int8)
    pad[:, 1:-1] = occupied
    diff = np.diff(pad, axis=1)
    rows_s, cols_s = np.nonzero(diff == 1)  # run starts (inclusive)
    _, cols_e = np.nonzero(diff == -1)  # run ends (exclusive), same order
    rects: list[tuple[int, int, int, int]] = []  # (row0, row1 excl, col0, col1 excl)
    open_runs: dict[tuple[int, int], int] = {}
    r_prev = -1
    bounds = np.searchsorted(rows_s, np.arange(H + 1))
    for r in range(H):  # one pass over rows at load time
        runs = set(zip(cols_s[bounds[r] : bounds[r + 1]].tolist(), cols_e[bounds[r] : bounds[r + 1]].tolist(), strict=True))
        for key in [k for k in open_runs if k not in runs]:
            rects.append((open_runs.pop(key), r, *key))
        for key in runs:
            open_runs.setdefault(key, r)
        r_prev = r
    for key, r0 in open_runs.items():
        rects.append((r0, r_prev + 1, *key))
    if not rects:
        return np.zeros((0, 5), dtype=np.float32)
    a = np.asarray(rects, dtype=np.float64)
    r0, r1, c0, c1 = a.T
    cx = 0.5 * (c0 + c1) * resolution
    cy = (H - 0.5 * (r0 + r1)) * resolution
    return np.stack([cx, cy, 0.5 * (c1 - c0) * resolution, 0.5 * (r1 - r0) * resolution, np.zeros_like(cx)], 1).astype(np.float32)


def grid_world(occupied: np.ndarray, resolution: float) -> World:
    """One World from a (H, W) bool occupancy grid with `resolution` [m/cell], closed by walls."""
    if occupied.ndim != 2 or min(occupied.shape) < 1:
        raise ConfigError(f"occupancy grid must be 2-D, got shape {occupied.shape}")
    if not resolution or resolution <= 0:
        raise ConfigError("an occupancy grid needs resolution > 0 (metres per cell)")
    H, W = occupied.shape
    ex, ey = W * resolution, H * resolution
    check_world_size(ex, ey, f"the {W} x {H} grid at {resolution:g} m/cell")
    boxes = np.concatenate([grid_to_boxes(occupied.astype(bool), resolution), boundary_walls(ex, ey)])
    return World(
        torch.from_numpy(boxes)[None],
        torch.ones(1, len(boxes), dtype=torch.bool),
        torch.tensor([[ex, ey]], dtype=torch.float32),
    )


def _load_json(path: Path) -> World:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # ValueError: JSONDecodeError, 4300+ digits
        raise ConfigError(f"cannot read world file {path}: {exc}") from exc
    if not isinstance(data, dict) or "extent" not in data or "boxes" not in data:
        raise ConfigError(f"{path}: world JSON needs keys 'extent' [x, y] and 'boxes' [[cx, cy, hx, hy, yaw], ...]")
    try:
        extent = np.asarray(data["extent"], dtype=np.float32)
        boxes = np.asarray(data["boxes"], dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: 'extent' and 'boxes' must be numbers: {exc}") from exc
    if extent.shape != (2,) or not np.all(extent > 0):
        raise ConfigError(f"{path}: 'extent' must be two positive numbers [x, y], got {data['extent']}")
    if boxes.ndim != 2 or boxes.shape[0] == 0 or boxes.shape[1] != 5:
        raise ConfigError(f"{path}: 'boxes' must be a non-empty list of [cx, cy, hx, hy, yaw]")
    if not np.all(np.isfinite(boxes)) or np.any(boxes[:, 2:4] < 0):
        raise ConfigError(f"{path}: boxes must be finite with non-negative half-sizes")
    return _box_world(extent, boxes)


def _box_world(extent: np.ndarray, boxes: np.ndarray) -> World:
    """World (W = 1) of `boxes` (B, 5) float32 in a field of `extent` (2,) float32 [m]."""
    check_world_size(float(extent[0]), float(extent[1]), "the box world")
    return World(
        torch.from_numpy(boxes)[None], torch.ones(1, len(boxes), dtype=torch.bool), torch.from_numpy(extent)[None]
    )


def world_from_document(document: dict[str, Any]) -> World:
    """The World (W = 1) of a world in the service's JSON form (`world_document`'s output,
    already validated by the API's schema): {"extent", "boxes"} or {"grid", "resolution"}."""
    if document.get("grid") is not None:
        return grid_world(np.asarray(document["grid"], dtype=bool), float(document["resolution"]))
    return _box_world(np.asarray(document["extent"], dtype=np.float32),
                      np.asarray(document["boxes"], dtype=np.float32).reshape(-1, 5))


def _load_png(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        img = Image.open(path).convert("L")
    except (OSError, UnidentifiedImageError) as exc:
        raise ConfigError(f"cannot read image {path}: {exc}") from exc
    return np.asarray(img) < 128  # dark pixel = occupied


def _load_npy(path: Path) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read array {path}: {exc}") from exc
    if arr.ndim != 2:
        raise ConfigError(f"{path}: occupancy array must be 2-D, got shape {arr.shape}")
    if arr.dtype != bool and not (np.issubdtype(arr.dtype, np.number) and np.isin(arr, (0, 1)).all()):
        raise ConfigError(f"{path}: occupancy array must be bool or 0/1 values")
    return arr.astype(bool)


def world_document(path: str | Path, resolution: float | None = None) -> dict[str, Any]:
    """A world file as the service's JSON form (docs/API.md "User worlds"): a `.json` box
    file as {"extent", "boxes"}; a `.png` / `.npy` grid as {"grid": rows top to bottom,
    1 = occupied, "resolution"}. ConfigError for an unreadable file, a missing resolution
    of a grid, or a resolution given for a box file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        if resolution is not None:
            raise ConfigError(f"world file {path}: a box world has no --resolution (that is for .png / .npy grids)")
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"cannot read world file {path}: {exc}") from exc
        if not isinstance(data, dict) or "boxes" not in data or "extent" not in data:
            raise ConfigError(f"world file {path}: needs 'extent' and 'boxes'")
        return {"extent": data["extent"], "boxes": data["boxes"]}
    if suffix not in (".png", ".npy"):
        raise ConfigError(f"world file {path}: expected .json, .png or .npy")
    if not path.is_file():  # before asking for a resolution the file would not need
        raise ConfigError(f"cannot read world file {path}: no such file")
    if resolution is None:
        raise ConfigError(f"world file {path}: an occupancy grid needs --resolution [m/cell]")
    occupied = _load_png(path) if suffix == ".png" else _load_npy(path)
    return {"grid": occupied.astype(int).tolist(), "resolution": float(resolution)}


def load_world(path: str | Path, resolution: float | None = None) -> World:
    """Load one world from a file.

    Args:
        path: `.json` ({"extent": [x, y], "boxes": [[cx, cy, hx, hy, yaw], ...]}, metres and
            radians), `.png` (dark pixel = occupied) or `.npy` (2-D bool or 0/1 grid).
        resolution: metres per grid cell (required for PNG / .npy, ignored for JSON).
    Returns:
        World with W = 1.
    Raises:
        ConfigError: unreadable file, unknown suffix, bad shape or values.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"world file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".json":
        return _load_json(path)
    if suffix not in (".png", ".npy"):
        raise ConfigError(f"unknown world file type {suffix!r} (use .json, .png or .npy)")
    if resolution is None or resolution <= 0:
        raise ConfigError(f"{path}: an occupancy grid needs --resolution > 0 (metres per cell)")
    grid = _load_png(path) if suffix == ".png" else _load_npy(path)
    return grid_world(grid, resolution)


def save_world(world: World, path: str | Path, w: int = 0) -> None:
    """Write world `w` as JSON (valid boxes only), readable by `load_world`."""
    boxes = world.boxes[w][world.valid[w]].tolist()
    Path(path).write_text(json.dumps({"extent": world.extent[w].tolist(), "boxes": boxes}))
