"""User worlds: a user's box file or occupancy grid and start-goal pairs as a suite."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.errors import ConfigError
from cenav.eval.runner import EvalRequest, run_evaluation
from cenav.eval.user_suite import load_user_suite, parse_pairs, suite_from_world
from cenav.world.io import load_world

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()

# an 8 m x 6 m room: walls, and a 1 m pillar in the middle
BOXES = {"extent": [8.0, 6.0], "boxes": [[4.0, 3.0, 0.5, 0.5, 0.0], [4.0, 0.05, 4.0, 0.05, 0.0],
                                         [4.0, 5.95, 4.0, 0.05, 0.0], [0.05, 3.0, 0.05, 3.0, 0.0],
                                         [7.95, 3.0, 0.05, 3.0, 0.0]]}
PAIRS = [{"start": [1.0, 3.0], "goal": [7.0, 3.0]}, {"start": [1.0, 1.0], "goal": [6.5, 5.0], "yaw": 0.0}]


def _files(tmp_path: Path, pairs: list[dict] = PAIRS) -> tuple[Path, Path]:
    world, pairs_file = tmp_path / "room.json", tmp_path / "pairs.json"
    world.write_text(json.dumps(BOXES))
    pairs_file.write_text(json.dumps(pairs))
    return world, pairs_file


def test_the_user_suite_computes_shortest_paths_around_the_pillar(tmp_path: Path) -> None:
    world, pairs = _files(tmp_path)
    suite = load_user_suite(world, pairs, radius=0.25)
    assert suite.name == "user:room.json" and suite.num_pairs == 2 and suite.levels == (5,)
    straight = np.linalg.norm(suite.goal - suite.start, axis=1)
    assert suite.shortest[0] > straight[0] + 0.05  # the pillar blocks the straight line
    assert np.all(suite.shortest < 1.1 * straight + 0.5)
    assert suite.yaw[0] == 0.0 and suite.yaw[1] == 0.0
    assert suite.world().extent.tolist() == [[8.0, 6.0]]


def test_an_occupancy_grid_world_gives_the_same_kind_of_suite(tmp_path: Path) -> None:
    grid = np.zeros((30, 40), dtype=bool)  # 0.2 m cells: 8 m x 6 m
    grid[12:18, 18:22] = True  # a 0.8 m x 1.2 m block in the middle
    np.save(tmp_path / "map.npy", grid)
    world = load_world(tmp_path / "map.npy", resolution=0.2)
    start, goal, yaw = parse_pairs(PAIRS)
    suite = suite_from_world(world, start, goal, radius=0.25, yaw=yaw)
    assert np.all(np.isfinite(suite.shortest)) and suite.shortest[0] > 6.0


def test_pairs_inside_obstacles_outside_the_world_or_cut_off_are_refused_by_index(tmp_path: Path) -> None:
    world = load_world(_files(tmp_path)[0])
    start = np.array([[1.0, 3.0], [4.1, 3.0], [1.0, 1.0], [9.0, 1.0]])
    goal = np.array([[7.0, 3.0], [7.0, 3.0], [1.0, 5.7], [1.0, 1.0]])
    with pytest.raises(ConfigError) as err:
        suite_from_world(world, start, goal, radius=0.25)
    msg = str(err.value)
    assert "3 start-goal pair(s) refused" in msg
    assert "pair 1: start (4.10, 3.00) is inside an obstacle" in msg
    assert "pair 2: goal (1.00, 5.70) is inside an obstacle" in msg  # 0.25 m robot at the wall
    assert "pair 3: start (9.00, 1.00) lies outside the world [0, 8] x [0, 6]" in msg
    assert "pair 0" not in msg
    closed = {"extent": [8.0, 6.0], "boxes": BOXES["boxes"] + [[4.0, 3.0, 0.2, 3.0, 0.0]]}  # a full wall
    (tmp_path / "closed.json").write_text(json.dumps(closed))
    with pytest.raises(ConfigError, match=r"pair 0: no collision-free path from \(1.00, 3.00\) to \(7.00, 3.00\)"):
        suite_from_world(load_world(tmp_path / "closed.json"), start[:1], goal[:1], radius=0.25)


@pytest.mark.parametrize("bad, field", [
    ([], "non-empty"), ([{"start": [1, 2]}], "pair 0 must be an object"),
    ([{"start": [1, 2], "goal": [1, "x"]}], "pair 0 'goal' must be two finite numbers"),
    ([{"start": [1, 2], "goal": [3, 4]}, {"start": [1, 2], "goal": [3, 4], "yaw": None}], "pair 1 'yaw'"),
])
def test_malformed_pairs_name_the_pair_and_field(bad: list, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        parse_pairs(bad)


def test_run_evaluation_on_a_user_world_reports_its_suite(tmp_path: Path) -> None:
    world, pairs = _files(tmp_path)
    req = EvalRequest(robot="go2", policy="dwa", world=str(world), pairs=str(pairs))
    report = run_evaluation(req, tmp_path / "out")
    assert report.suite == "user:room.json" and report.outcome.shape == (2,)
    assert report.shortest[0] > 6.0
    with pytest.raises(ConfigError, match="needs its start-goal pairs"):
        run_evaluation(EvalRequest(world=str(world)), tmp_path / "out")


def test_cli_eval_on_a_user_world_prints_its_metrics(tmp_path: Path) -> None:
    world, pairs = _files(tmp_path)
    result = runner.invoke(_app, ["eval", "--policy", "dwa", "--robot", "go2", "--world", str(world),
                                  "--pairs", str(pairs), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["suite"] == "user:room.json" and set(data["metrics"]) == {"sr_no5", "spl_no5", "msr", "mspl"}
    assert data["levels"][0]["episodes"] == 2


def test_cli_refuses_a_pair_inside_a_box_with_one_error_line_and_exit_2(tmp_path: Path) -> None:
    world, pairs = _files(tmp_path, [PAIRS[0], {"start": [4.0, 3.2], "goal": [7.0, 3.0]}])
    proc = subprocess.run(
        [sys.executable, "-c", "from cenav.cli.main import app; app()", "eval", "--robot", "go2",
         "--world", str(world), "--pairs", str(pairs)],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: 1 start-goal pair(s) refused for a robot of radius 0.25 m: "
        "pair 1: start (4.00, 3.20) is inside an obstacle"
    ]


def test_cli_refuses_a_suite_together_with_a_world_and_pairs_without_one(tmp_path: Path) -> None:
    world, pairs = _files(tmp_path)
    with pytest.raises(ConfigError, match="either --suite or --world"):
        runner.invoke(_app, ["eval", "--world", str(world), "--pairs", str(pairs), "--suite", "smoke"],
                      catch_exceptions=False)
    with pytest.raises(ConfigError, match="--pairs and --resolution need --world"):
        runner.invoke(_app, ["eval", "--pairs", str(pairs)], catch_exceptions=False)
