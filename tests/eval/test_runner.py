"""Evaluation runner: outcomes, path lengths, metrics and saved reports."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import Tensor

from cenav.embodiments.ideal import IdealPlant
from cenav.errors import ConfigError
from cenav.eval.outcome import Outcome
from cenav.eval.runner import EvalRequest, evaluate, run_evaluation
from cenav.eval.suite import Suite, suite_checksum
from cenav.reporting import Cancelled, NullReporter
from cenav.sim.observation import Observation
from cenav.world.walls import boundary_walls


def _empty_suite() -> Suite:
    """One empty 10 m square, two pairs: (1,5) -> (9,5) facing the goal, and (5,2) -> (5,8)
    with the robot facing away from the goal (towards the bottom wall)."""
    boxes = boundary_walls(10.0, 10.0)[None]
    start = np.array([[1.0, 5.0], [5.0, 2.0]], np.float32)
    goal = np.array([[9.0, 5.0], [5.0, 8.0]], np.float32)
    yaw = np.array([0.0, -math.pi / 2], np.float32)
    level = np.zeros(2, np.int64)
    digest = suite_checksum("empty", 1, 10.0, (100,), boxes, start, goal, yaw, level)
    return Suite("empty", 1, 10.0, (100,), boxes, start, goal, yaw, level,
                 np.array([8.0, 6.0]), 0.2, digest)


class StraightToGoal:
    """Drives at 1 m/s straight at the goal (body-frame unit goal direction from obs.state)."""

    def reset(self, mask: Tensor | None = None) -> None:
        pass

    def act(self, obs: Observation) -> Tensor:
        v = obs.state[:, :2] * 1.0
        return torch.cat([v, torch.zeros_like(v[:, :1])], dim=1)


class Forward:
    """Drives forward at 1 m/s whatever happens."""

    def reset(self, mask: Tensor | None = None) -> None:
        pass

    def act(self, obs: Observation) -> Tensor:
        cmd = torch.zeros(obs.pose.shape[0], 3)
        cmd[:, 0] = 1.0
        return cmd


def test_straight_to_goal_succeeds_and_a_wall_crash_is_a_collision_with_spl_zero() -> None:
    suite = _empty_suite()
    report = evaluate(Forward(), lambda n: IdealPlant(n), suite)
    # pair 0 faces its goal: forward reaches it; pair 1 faces the bottom wall 2 m away
    assert report.outcome.tolist() == [Outcome.SUCCESS, Outcome.COLLISION]
    assert report.path_length[0] == pytest.approx(8.0 - 0.3, abs=0.11)  # stops inside 0.3 m
    assert report.path_length[1] == pytest.approx(2.0 - 0.2, abs=0.11)  # 0.2 m radius hits the wall
    spl_0 = 8.0 / max(report.path_length[0], 8.0)
    assert report.metrics["spl_no100"] == pytest.approx((spl_0 + 0.0) / 2)
    assert report.metrics["sr_no100"] == 0.5 and report.metrics["msr"] == 0.5

    straight = evaluate(StraightToGoal(), lambda n: IdealPlant(n), suite)
    assert straight.outcome.tolist() == [Outcome.SUCCESS, Outcome.SUCCESS]
    assert straight.metrics["msr"] == 1.0
    assert straight.metrics["mspl"] == pytest.approx(1.0)  # p_i < ℓ_i by the 0.3 m tolerance
    # the trajectory starts at the start and is frozen at the end of the episode
    traj = straight.trajectories
    assert traj is not None and traj.shape[0] == 2
    assert np.allclose(traj[1, 0, :2], [5.0, 2.0], atol=1e-2)
    assert np.linalg.norm(traj[1, -1, :2].astype(np.float64) - [5.0, 8.0]) < 0.31


def test_an_episode_that_never_arrives_times_out_after_the_time_limit() -> None:
    class Still(Forward):
        def act(self, obs: Observation) -> Tensor:
            return torch.zeros(obs.pose.shape[0], 3)

    report = evaluate(Still(), lambda n: IdealPlant(n), _empty_suite(), keep_trajectories=False)
    assert report.outcome.tolist() == [Outcome.TIMEOUT, Outcome.TIMEOUT]
    # T_max = ℓ / (0.5 * 1.5 m/s) + 20 s
    assert report.time.tolist() == pytest.approx([8.0 / 0.75 + 20.0, 6.0 / 0.75 + 20.0], abs=0.11)
    assert report.metrics["msr"] == 0.0 and report.trajectories is None


def test_dwa_runs_the_smoke_suite_and_saves_a_report(tmp_path: Path) -> None:
    report = run_evaluation(EvalRequest(robot="go2", policy="dwa", suite="smoke"), tmp_path)
    data = json.loads((tmp_path / "report.json").read_text())
    assert set(data["metrics"]) == {"sr_no100", "spl_no100", "msr", "mspl"}
    assert len(data["episodes"]) == 4
    with np.load(tmp_path / "trajectories.npz") as npz:
        assert npz["trajectories"].shape[0] == 4
    assert 0.0 <= report.metrics["mspl"] <= report.metrics["msr"] <= 1.0
    assert set(report.outcome.tolist()) <= {Outcome.SUCCESS, Outcome.COLLISION, Outcome.TIMEOUT}


def test_a_cancel_request_stops_the_evaluation() -> None:
    class Stop(NullReporter):
        def should_stop(self) -> bool:
            return True

    with pytest.raises(Cancelled):
        evaluate(Forward(), lambda n: IdealPlant(n), _empty_suite(), reporter=Stop())


def test_unknown_policy_robot_or_suite_is_a_config_error(tmp_path: Path) -> None:
    for req in (
        EvalRequest(policy="nope", suite="smoke"),
        EvalRequest(robot="nope", suite="smoke"),
        EvalRequest(suite="nope"),
    ):
        with pytest.raises(ConfigError):
            run_evaluation(req, tmp_path)


def test_the_seed_of_an_evaluation_draws_a_sampling_experts_samples(tmp_path: Path) -> None:
    """On the noise-free ideal agent only the expert's samples can vary: seed 1 moves the
    GE-only VelFlow and not the (deterministic) regression; seed 0 repeats itself."""

    def rollouts(policy: str, seed: int, run: str) -> np.ndarray:
        run_evaluation(EvalRequest(robot="ideal", policy=policy, suite="smoke", seed=seed), tmp_path / run)
        with np.load(tmp_path / run / "trajectories.npz") as npz:
            return npz["trajectories"]

    flow0 = rollouts("velflow", 0, "f0")
    assert np.array_equal(flow0, rollouts("velflow", 0, "f0b"))
    assert not np.array_equal(flow0, rollouts("velflow", 1, "f1"))
    assert np.array_equal(rollouts("regression", 0, "r0"), rollouts("regression", 1, "r1"))
