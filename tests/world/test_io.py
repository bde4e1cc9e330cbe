"""load_world reads JSON boxes, PNG and .npy occupancy grids, and rejects bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from cenav.errors import ConfigError
from cenav.world.forest import obstacle_forest
from cenav.world.io import grid_to_boxes, load_world, save_world


def test_json_round_trip_keeps_boxes_and_extent(tmp_path: Path) -> None:
    world = obstacle_forest(1, size=15.0, num_obstacles=30, seed=3)
    save_world(world, tmp_path / "w.json")
    back = load_world(tmp_path / "w.json")
    assert torch.allclose(back.boxes, world.boxes) and torch.equal(back.extent, world.extent)


def _grid() -> np.ndarray:
    g = np.zeros((40, 60), dtype=bool)
    g[5:15, 10:20] = True  # a square block
    g[30:32, 0:50] = True  # a long wall
    g[20, 55] = True  # a single cell
    return g


def test_grid_merges_cells_into_few_boxes_covering_them_exactly() -> None:
    g = _grid()
    boxes = grid_to_boxes(g, 0.1)
    assert len(boxes) == 3
    assert (4 * boxes[:, 2] * boxes[:, 3]).sum() == pytest.approx(g.sum() * 0.01, rel=1e-5)


def test_npy_and_png_grids_load_the_same_world(tmp_path: Path) -> None:
    g = _grid()
    np.save(tmp_path / "g.npy", g.astype(np.uint8))
    Image.fromarray(np.where(g, 0, 255).astype(np.uint8)).save(tmp_path / "g.png")
    a = load_world(tmp_path / "g.npy", resolution=0.1)
    b = load_world(tmp_path / "g.png", resolution=0.1)
    assert a.extent.tolist() == [[6.0, 4.0]]
    assert torch.allclose(a.boxes, b.boxes)
    # image convention: row 30-31 (near the bottom) is the wall at y in [0.8, 1.0]
    wi = torch.zeros(2, dtype=torch.long)
    assert a.collides(torch.tensor([[2.5, 0.9], [2.5, 2.0]]), 0.05, wi).tolist() == [True, False]


@pytest.mark.parametrize(
    ("name", "content", "resolution", "message"),
    [
        ("w.json", '{"extent": [10, 10]}', None, "'boxes'"),
        ("w.json", '{"extent": [10], "boxes": [[1, 1, 1, 1, 0]]}', None, "extent"),
        ("w.json", '{"extent": [10, 10], "boxes": [[1, 1, 1]]}', None, "boxes"),
        ("w.json", '{"extent": [10, 10], "boxes": [[1, 1, -1, 1, 0]]}', None, "half-sizes"),
        ("w.json", "not json", None, "cannot read"),
        ("w.txt", "x", None, "unknown world file type"),
    ],
)
def test_bad_world_files_raise_one_line_config_errors(
    tmp_path: Path, name: str, content: str, resolution: float | None, message: str
) -> None:
    (tmp_path / name).write_text(content)
    with pytest.raises(ConfigError, match=message) as err:
        load_world(tmp_path / name, resolution)
    assert "\n" not in str(err.value)


def test_bad_grids_raise_config_errors(tmp_path: Path) -> None:
    np.save(tmp_path / "a.npy", np.zeros((4, 4, 2)))
    np.save(tmp_path / "b.npy", np.full((4, 4), 0.5))
    np.save(tmp_path / "c.npy", np.zeros((4, 4), dtype=bool))
    with pytest.raises(ConfigError, match="2-D"):
        load_world(tmp_path / "a.npy", 0.1)
    with pytest.raises(ConfigError, match="0/1"):
        load_world(tmp_path / "b.npy", 0.1)
    with pytest.raises(ConfigError, match="resolution"):
        load_world(tmp_path / "c.npy")
    with pytest.raises(ConfigError, match="not found"):
        load_world(tmp_path / "missing.json")


def test_a_world_larger_than_the_path_search_holds_is_refused_naming_its_size(tmp_path: Path) -> None:
    from cenav.world.io import MAX_WORLD_AREA_M2, grid_world

    big = tmp_path / "big.json"
    big.write_text(json.dumps({"extent": [200.0, 100.0], "boxes": [[5.0, 5.0, 1.0, 1.0, 0.0]]}))
    with pytest.raises(ConfigError, match=r"the box world is 200 m x 100 m = 20,000 m\^2; the largest world"):
        load_world(big)
    with pytest.raises(ConfigError, match=r"the 101 x 100 grid at 1 m/cell is 101 m x 100 m"):
        grid_world(np.zeros((100, 101), dtype=bool), 1.0)
    assert grid_world(np.zeros((100, 100), dtype=bool), 1.0).extent[0].tolist() == [100.0, 100.0]
    assert MAX_WORLD_AREA_M2 == 100.0 * 100.0
