"""MuJoCo Go2 on the learned walking policy: it walks at the commanded speed."""

from __future__ import annotations

import pytest
import torch

from cenav.embodiments.go2_mujoco import GO2_INSTALL, go2_unavailable_reason

_REASON = go2_unavailable_reason()
pytestmark = pytest.mark.skipif(bool(_REASON), reason=_REASON or GO2_INSTALL)


def _walk(command: tuple[float, float, float], seconds: float) -> tuple[torch.Tensor, object]:
    from cenav.embodiments.go2_mujoco import Go2MujocoPlant

    plant = Go2MujocoPlant(num_envs=1)
    velocities = torch.stack([
        plant.step(torch.tensor([command]), 0.1).velocity[0] for _ in range(round(seconds / 0.1))
    ])
    return velocities, plant


def test_the_go2_walks_half_a_metre_per_second_for_ten_seconds_without_falling() -> None:
    velocities, plant = _walk((0.5, 0.0, 0.0), 10.0)
    assert abs(float(velocities[:, 0].mean()) - 0.5) < 0.1  # mean over the whole 10 s
    assert abs(float(velocities[:, 1].mean())) < 0.1
    assert not bool(plant.fallen.any())
    assert 4.0 < float(plant.pose[0, 0]) < 6.0


def test_the_go2_turns_and_side_steps_on_command() -> None:
    velocities, plant = _walk((0.0, 0.3, 0.6), 4.0)
    late = velocities[20:].mean(0)
    assert abs(float(late[1]) - 0.3) < 0.1 and abs(float(late[2]) - 0.6) < 0.15
    assert not bool(plant.fallen.any())


def test_the_go2_is_stopped_by_a_wall_of_the_world() -> None:
    from cenav.embodiments.go2_mujoco import Go2MujocoPlant
    from cenav.world.world import World

    wall = torch.tensor([[[2.1, 5.0, 0.1, 2.0, 0.0]]])  # face at x = 2.0
    world = World(wall, torch.ones(1, 1, dtype=torch.bool), torch.tensor([[10.0, 10.0]]))
    plant = Go2MujocoPlant(num_envs=1, world=world)
    plant.place(torch.tensor([[1.0, 5.0, 0.0]]), torch.tensor([0]))
    plant.reset()
    for _ in range(40):  # 4 s at 0.8 m/s would carry the trunk 3.2 m, through the wall
        plant.step(torch.tensor([[0.8, 0.0, 0.0]]), 0.1)
    assert 1.3 < float(plant.pose[0, 0]) < 2.0 - 0.2  # the head (0.34 m ahead) meets the wall
