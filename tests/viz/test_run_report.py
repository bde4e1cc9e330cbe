"""A run folder's report: the suite that ran is rebuilt exactly (a user world's from the files
beside it) and the robot shows by its name, not its profile file's path."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import evaluate_user_world

from cenav.errors import ConfigError
from cenav.eval.user_suite import load_pairs
from cenav.viz.rollouts import load_rollouts
from cenav.viz.run_report import read_report, report_suite, robot_name, run_robot_name
from cenav.world.io import load_world


def copy_run(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "jobs" / "j-copy" / "out"))


def edit_report(folder: Path, **changes: object) -> None:
    report = read_report(folder)
    (folder / "report.json").write_text(json.dumps({**report, **changes}))


def test_a_user_world_evaluation_loads_with_its_own_world_and_goals(user_world_run: Path) -> None:
    report = read_report(user_world_run)
    assert report["suite"] == "user:world.json"
    rs = load_rollouts(user_world_run)
    world = load_world(user_world_run / "world.json")
    start, goal, _ = load_pairs(user_world_run / "pairs.json")
    np.testing.assert_array_equal(rs.world.boxes.numpy(), world.boxes.numpy())
    np.testing.assert_array_equal(rs.world.extent.numpy(), [[10.0, 10.0]])
    np.testing.assert_array_equal(rs.goals, goal)
    np.testing.assert_allclose(rs.poses[:, 0, :2], start, atol=1e-2)  # float16 trajectories
    assert rs.num_episodes == 2 and rs.world_idx.tolist() == [0, 0] and rs.levels.tolist() == [1, 1]
    assert report_suite(user_world_run, report).checksum == report["suite_checksum"]


def test_a_user_suite_is_rebuilt_after_the_jobs_folder_moved(user_world_run: Path, tmp_path: Path) -> None:
    moved = copy_run(user_world_run, tmp_path)
    edit_report(moved, robot="/gone/jobs/j-user/out/robot_myjson.yaml")  # the radius comes from moved/robot_myjson.yaml
    assert load_rollouts(moved).num_episodes == 2


def test_changed_or_missing_user_world_files_are_refused_by_name(user_world_run: Path, tmp_path: Path) -> None:
    run = copy_run(user_world_run, tmp_path)
    (run / "pairs.json").write_text(json.dumps([{"start": [1, 1], "goal": [9, 8]}, {"start": [1, 9], "goal": [9, 1]}]))
    with pytest.raises(ConfigError, match="is not the one the run evaluated"):
        load_rollouts(run)
    (run / "world.json").unlink()
    with pytest.raises(ConfigError, match=r"needs world\.json in the run folder"):
        load_rollouts(run)
    edit_report(run, suite="user:../world.json")
    with pytest.raises(ConfigError, match="not a file name"):
        load_rollouts(run)


def test_a_grid_world_is_rebuilt_with_the_resolution_the_report_records(tmp_path: Path) -> None:
    run = evaluate_user_world(tmp_path / "jobs" / "j-grid" / "out", "world.npy", resolution=0.5)
    assert read_report(run)["resolution"] == 0.5  # the runner records it
    rs = load_rollouts(run)
    np.testing.assert_array_equal(rs.world.extent.numpy(), [[10.0, 10.0]])
    report = read_report(run)
    del report["resolution"]  # a report of an earlier release
    (run / "report.json").write_text(json.dumps(report))
    with pytest.raises(ConfigError, match=r"records no resolution \[m/cell\] for the grid world world.npy"):
        load_rollouts(run)
    edit_report(run, resolution=0.55)  # an 11 x 11 m grid: other boxes, another checksum
    with pytest.raises(ConfigError, match="is not the one the run evaluated"):
        load_rollouts(run)


def test_a_cut_builtin_suite_shows_the_goals_of_the_pairs_that_ran(tmp_path: Path) -> None:
    from cenav.eval.suite import get_suite

    cut = get_suite("quick").first_pairs(2)  # 2 pairs of each level, not the first 2 L pairs
    n = cut.num_pairs
    np.savez(tmp_path / "trajectories.npz", trajectories=np.zeros((n, 3, 3), np.float16), steps=np.full(n, 2),
             outcome=np.ones(n, np.int8), level=cut.level)
    (tmp_path / "report.json").write_text(json.dumps({"suite": "quick", "suite_version": cut.version,
                                                      "suite_checksum": cut.checksum, "pairs_per_level": 2}))
    np.testing.assert_array_equal(load_rollouts(tmp_path).goals, cut.goal)


def test_a_user_robot_shows_by_its_profile_name(user_world_run: Path, tmp_path: Path) -> None:
    assert read_report(user_world_run)["robot"].endswith("robot_myjson.yaml")
    assert run_robot_name(user_world_run) == "myjson"
    assert robot_name(tmp_path, {"robot": "go2"}) == "go2"
    assert robot_name(tmp_path, {"robot": "ideal"}) == "ideal"
    assert robot_name(tmp_path, {"robot": "/gone/robot_spot-2.yaml"}) == "spot-2"  # unreadable: the file name
    assert robot_name(tmp_path, {"robot": "/x/robot_a.yaml", "robot_name": "alpha"}) == "alpha"
    assert run_robot_name(tmp_path) == ""  # no report


def test_a_builtin_suite_is_the_version_that_ran(tmp_path: Path) -> None:
    from cenav.eval.suite import get_suite

    v1 = get_suite("quick-v1")  # named "quick", version 1
    assert v1.name == "quick" and v1.checksum != get_suite("quick").checksum
    suite = report_suite(tmp_path, {"suite": "quick", "suite_version": 1, "suite_checksum": v1.checksum})
    assert suite.checksum == v1.checksum
