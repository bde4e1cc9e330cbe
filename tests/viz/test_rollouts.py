"""RolloutSet: the run-folder format round-trips and finished robots stay where they ended."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cenav.errors import ConfigError
from cenav.viz.decision_point import decision_point_world
from cenav.viz.rollouts import RolloutSet, find_runs, load_rollouts


def make_rollouts(n: int = 5, t: int = 12) -> RolloutSet:
    poses = np.zeros((n, t, 3), np.float32)
    poses[..., 0] = np.linspace(1.0, 5.0, t)
    poses[..., 1] = np.linspace(2.0, 8.0, n)[:, None]
    lengths = np.arange(n) + 3
    return RolloutSet(
        decision_point_world(), poses, lengths, np.ones(n, np.int8), poses[:, -1, :2].copy(),
        np.zeros(n, np.int64), np.full(n, 100, np.int64),
    )


def test_saved_rollouts_load_back_identically(tmp_path: Path) -> None:
    rs = make_rollouts()
    rs.save(tmp_path / "run-1")
    back = load_rollouts(tmp_path / "run-1")
    np.testing.assert_array_equal(back.poses, rs.poses)
    np.testing.assert_array_equal(back.lengths, rs.lengths)
    np.testing.assert_array_equal(back.world.boxes.numpy(), rs.world.boxes.numpy())
    assert back.levels.tolist() == [100] * 5 and back.dt == pytest.approx(0.1)
    assert list(find_runs(tmp_path)) == ["run-1"]


def test_pose_after_the_end_of_an_episode_is_its_last_pose() -> None:
    rs = make_rollouts()
    p = rs.pose_at(10)
    np.testing.assert_allclose(p[0], rs.poses[0, 2])  # length 3 -> last valid index 2
    np.testing.assert_allclose(p[4], rs.poses[4, 6])


def test_missing_or_incomplete_rollouts_raise_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no rollouts"):
        load_rollouts(tmp_path)
    np.savez(tmp_path / "trajectories.npz", poses=np.zeros((1, 2, 3)))
    with pytest.raises(ConfigError, match="lengths"):
        load_rollouts(tmp_path)


def test_path_points_are_the_valid_poses_and_the_goals_of_the_chosen_episodes() -> None:
    rs = make_rollouts()  # lengths 3, 4, 5, 6, 7
    xy = rs.path_xy(np.array([0, 2]))
    assert xy.shape == (3 + 5 + 2, 2)
    np.testing.assert_allclose(xy[:3], rs.poses[0, :3, :2])
    np.testing.assert_allclose(xy[3:8], rs.poses[2, :5, :2])
    np.testing.assert_allclose(xy[8:], rs.goals[[0, 2]])
    assert rs.path_xy().shape == (int(rs.lengths.sum()) + 5, 2)
