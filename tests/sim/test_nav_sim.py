"""NavSim integrates achieved body velocity, flags collisions and goals, and observes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cenav.embodiments.ideal import IdealPlant
from cenav.sim.nav_sim import NavSim, SimParams
from cenav.world.walls import boundary_walls
from cenav.world.world import World


@pytest.fixture(autouse=True)
def _eager(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CENAV_COMPILE", "0")


def _world() -> World:
    boxes = np.concatenate([np.array([[5.0, 5.0, 0.5, 0.5, 0.0]], np.float32), boundary_walls(10.0, 10.0)])
    return World(torch.from_numpy(boxes)[None], torch.ones(1, 5, dtype=torch.bool), torch.tensor([[10.0, 10.0]]))


def _sim(n: int = 3) -> NavSim:
    return NavSim(_world(), IdealPlant(n), SimParams())


def test_constant_command_moves_robot_by_v_dt_along_its_heading() -> None:
    sim = _sim(2)
    yaw = torch.tensor([0.0, math.pi / 2])
    sim.reset(torch.tensor([[1.0, 1.0], [8.0, 1.0]]), yaw, torch.tensor([[9.0, 1.0], [8.0, 9.0]]), torch.zeros(2, dtype=torch.long))
    cmd = torch.tensor([[1.0, 0.0, 0.0], [0.5, 0.2, 0.0]])
    for _ in range(5):
        res = sim.step(cmd)
    assert sim.pose[0].tolist() == pytest.approx([1.5, 1.0, 0.0], abs=1e-5)
    # heading +y: body x -> world +y, body y (left) -> world -x
    assert sim.pose[1].tolist() == pytest.approx([8.0 - 0.1, 1.25, math.pi / 2], abs=1e-5)
    assert res.dist_prev[0].item() == pytest.approx(7.6, abs=1e-5)
    assert res.dist[0].item() == pytest.approx(7.5, abs=1e-5)
    assert torch.allclose(res.velocity, cmd)


def test_collision_and_goal_flags() -> None:
    sim = _sim(3)
    start = torch.tensor([[4.0, 5.0], [1.0, 1.0], [2.0, 2.0]])
    goal = torch.tensor([[9.0, 9.0], [1.25, 1.0], [9.0, 2.0]])
    sim.reset(start, torch.zeros(3), goal, torch.zeros(3, dtype=torch.long))
    res = sim.step(torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    # env 0 at x = 4.1: 0.4 m from the box face at 4.5 > 0.2; then 4.4 -> collided
    assert res.collided.tolist() == [False, False, False]
    assert res.reached.tolist() == [False, True, False]
    for _ in range(3):
        res = sim.step(torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    assert res.collided.tolist() == [True, False, False]


def test_observation_state_is_body_frame_goal_direction_velocity_and_distance() -> None:
    sim = _sim(1)
    obs = sim.reset(torch.tensor([[2.0, 2.0]]), torch.tensor([math.pi / 2]), torch.tensor([[5.0, 2.0]]), torch.zeros(1, dtype=torch.long))
    # goal is to the world +x = body right (-y)
    assert obs.state[0].tolist() == pytest.approx([0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 3.0], abs=1e-5)
    assert obs.scan.shape == (1, 144)
    res = sim.step(torch.tensor([[0.0, 0.0, 1.0]]))
    assert res.obs.state[0, 5].item() == pytest.approx(1.0)
    assert res.obs.pose[0, 2].item() == pytest.approx(math.pi / 2 + 0.1, abs=1e-5)


def test_reset_with_mask_only_touches_masked_envs() -> None:
    sim = _sim(3)
    sim.reset(torch.full((3, 2), 1.0), torch.zeros(3), torch.full((3, 2), 9.0), torch.zeros(3, dtype=torch.long))
    sim.step(torch.tensor([[1.0, 0.0, 0.0]] * 3))
    mask = torch.tensor([False, True, False])
    obs = sim.reset(torch.tensor([[2.0, 8.0]]), torch.tensor([1.0]), torch.tensor([[3.0, 3.0]]), torch.zeros(1, dtype=torch.long), mask=mask)
    assert sim.pose[:, 0].tolist() == pytest.approx([1.1, 2.0, 1.1])
    assert sim.velocity[1].tolist() == [0.0, 0.0, 0.0] and sim.velocity[0, 0].item() == pytest.approx(1.0)
    assert obs.goal[1].tolist() == [3.0, 3.0]
    ref = sim.world.scan(sim.pose[:, :2], sim.pose[:, 2], sim.world_idx)
    assert torch.allclose(obs.scan, ref)
