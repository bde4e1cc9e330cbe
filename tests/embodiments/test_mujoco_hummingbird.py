"""MuJoCo Hummingbird on its cascaded controller: fixed altitude while tracking steps."""

from __future__ import annotations

import numpy as np
import torch

from cenav.embodiments.hummingbird import F_MAX, HUMMINGBIRD_MJCF, HummingbirdPlant


def test_the_model_carries_the_rotors_published_mass_and_inertia() -> None:
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(HUMMINGBIRD_MJCF))
    assert abs(float(model.body_subtreemass[1]) - (0.68 + 4 * 0.009)) < 1e-9
    assert np.allclose(model.body_inertia[1], [0.00752, 0.00752, 0.01304])
    assert model.nu == 4 and np.allclose(model.actuator_ctrlrange[:, 1], 6.0)
    assert abs(F_MAX - 6.0) < 0.01  # k_f * 838^2


def test_the_hummingbird_holds_altitude_while_tracking_one_metre_per_second_steps() -> None:
    plant = HummingbirdPlant(num_envs=1)
    altitude = plant.gains.altitude
    steps = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 1.0)]
    worst = 0.0
    for vx, vy in steps:  # 3 s each
        velocities = []
        for _ in range(30):
            velocities.append(plant.step(torch.tensor([[vx, vy, 0.0]]), 0.1).velocity[0])
            worst = max(worst, abs(float(plant.data[0].qpos[2]) - altitude))
        settled = torch.stack(velocities[20:]).mean(0)  # the last second of the step
        assert abs(float(settled[0]) - vx) < 0.1 and abs(float(settled[1]) - vy) < 0.1, settled
    assert worst < 0.1
    assert not bool(plant.fallen.any())


def test_the_hummingbird_yaws_at_the_commanded_rate() -> None:
    plant = HummingbirdPlant(num_envs=1)
    rates = [float(plant.step(torch.tensor([[0.0, 0.0, 1.0]]), 0.1).velocity[0, 2])
             for _ in range(20)]
    assert abs(np.mean(rates[5:]) - 1.0) < 0.1
