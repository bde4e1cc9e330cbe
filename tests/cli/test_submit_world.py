"""`cenav-cli submit eval --world FILE --pairs PAIRS.json`: the files become the job's content."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cenav.errors import ConfigError
from cenav.world.io import world_document


def test_box_and_grid_files_become_the_services_world_document(tmp_path: Path) -> None:
    boxes = tmp_path / "w.json"
    boxes.write_text(json.dumps({"extent": [10, 8], "boxes": [[5, 4, 0.5, 0.5, 0.0]]}))
    assert world_document(boxes) == {"extent": [10, 8], "boxes": [[5, 4, 0.5, 0.5, 0.0]]}
    grid = np.zeros((4, 6), dtype=bool)
    grid[1, 2] = True
    np.save(tmp_path / "g.npy", grid)
    doc = world_document(tmp_path / "g.npy", 0.5)
    assert doc["resolution"] == 0.5 and doc["grid"][1][2] == 1 and sum(map(sum, doc["grid"])) == 1
    with pytest.raises(ConfigError, match="resolution"):
        world_document(tmp_path / "g.npy")


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    import os

    return subprocess.run([sys.executable, "-c", "from cenav.cli.main import app; app()", *args],
                          capture_output=True, text=True, timeout=60, env={**os.environ, **(env or {})})


def test_world_without_pairs_and_an_unreadable_pairs_file_are_refused_before_any_request(tmp_path: Path) -> None:
    boxes = tmp_path / "w.json"
    boxes.write_text(json.dumps({"extent": [10, 8], "boxes": [[5, 4, 0.5, 0.5, 0.0]]}))
    dead = ["--server", "http://127.0.0.1:9"]  # nothing listens: the refusal comes first
    proc = _cli("submit", "eval", "--robot", "go2", "--world", str(boxes), *dead)
    assert proc.returncode == 2 and proc.stderr.strip() == "error: --world and --pairs go together"
    bad = tmp_path / "pairs.json"
    bad.write_text("{not json")
    proc = _cli("submit", "eval", "--robot", "go2", "--world", str(boxes), "--pairs", str(bad), *dead)
    assert proc.returncode == 2 and proc.stderr.startswith("error: cannot read pairs file")


@pytest.mark.parametrize(("extra", "message"), [
    (["--suite", "quick"], "error: give either --suite or --world (with --pairs), not both"),
    (["--resolution", "0.05"], "a box world has no --resolution (that is for .png / .npy grids)"),
])
def test_a_world_with_a_suite_or_a_box_world_with_a_resolution_is_refused_before_any_request(
    tmp_path: Path, extra: list[str], message: str
) -> None:
    boxes = tmp_path / "w.json"
    boxes.write_text(json.dumps({"extent": [10, 8], "boxes": [[5, 4, 0.5, 0.5, 0.0]]}))
    pairs = tmp_path / "p.json"
    pairs.write_text(json.dumps([{"start": [1, 1], "goal": [9, 7]}]))
    proc = _cli("submit", "eval", "--robot", "go2", "--world", str(boxes), "--pairs", str(pairs), *extra,
                "--server", "http://127.0.0.1:9")
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_world_job_is_listed_as_its_world_not_the_default_suite() -> None:
    from cenav.cli.service import _job_line

    job = {"id": "j-1", "kind": "evaluate", "state": "queued", "progress": 0.0,
           "spec": {"robot": "go2", "policy": "dwa", "suite": "paper", "world": {"extent": [10, 8], "boxes": []},
                    "pairs": [{"start": [1, 1], "goal": [9, 7]}] * 3}}
    line = _job_line(job)
    assert "world=user world (3 pairs)" in line and "suite=" not in line


def test_a_missing_grid_world_is_reported_missing_not_asked_for_a_resolution(tmp_path: Path) -> None:
    pairs = tmp_path / "p.json"
    pairs.write_text(json.dumps([{"start": [1, 1], "goal": [9, 7]}]))
    missing = tmp_path / "world.png"
    proc = _cli("submit", "eval", "--robot", "go2", "--world", str(missing), "--pairs", str(pairs),
                "--server", "http://127.0.0.1:9")
    assert proc.returncode == 2 and proc.stderr.strip() == f"error: cannot read world file {missing}: no such file"


def test_a_pair_inside_a_box_is_refused_before_any_request(tmp_path: Path) -> None:
    boxes = tmp_path / "w.json"
    boxes.write_text(json.dumps({"extent": [10, 10], "boxes": [[5, 5, 0.5, 0.5, 0.0]]}))
    pairs = tmp_path / "p.json"
    pairs.write_text(json.dumps([{"start": [1, 1], "goal": [9, 9]}, {"start": [5, 5], "goal": [8, 8]}]))
    proc = _cli("submit", "eval", "--robot", "go2", "--world", str(boxes), "--pairs", str(pairs),
                "--server", "http://127.0.0.1:9")  # nothing listens: the refusal comes first
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == ("error: 1 start-goal pair(s) refused for a robot of radius 0.25 m: "
                                   "pair 1: start (5.00, 5.00) is inside an obstacle"), proc.stderr


def test_a_robot_of_the_local_store_is_not_used_to_check_the_services_pairs(tmp_path: Path) -> None:
    """A name that is not built in means the service's robot: a local profile of that name
    (here 0.5 m, wider than the gap) must not refuse pairs the service's robot can drive."""
    robots = tmp_path / "robots"
    robots.mkdir()
    (robots / "widebot.yaml").write_text("name: widebot\nradius: 0.5\nlimits: {vx: 1.0, vy: 0.5, vyaw: 1.0}\n")
    world = tmp_path / "gap.json"  # a wall across the field with a 0.95 m gap
    world.write_text(json.dumps({"extent": [10, 10], "boxes": [[5, 2.25, 0.1, 2.25, 0.0], [5, 7.725, 0.1, 2.275, 0.0]]}))
    pairs = tmp_path / "p.json"
    pairs.write_text(json.dumps([{"start": [2, 5], "goal": [8, 5]}]))
    proc = _cli("submit", "eval", "--robot", "widebot", "--world", str(world), "--pairs", str(pairs),
                "--server", "http://127.0.0.1:9", env={"CENAV_ROBOTS_DIR": str(robots)})
    assert proc.returncode != 0
    assert "refused for a robot" not in proc.stderr and "127.0.0.1:9" in proc.stderr, proc.stderr  # it was sent
