"""ControllerPlant: lag, latency, acceleration limit, clipping, reset(mask), tilt, seeding."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from cenav.embodiments import (
    Axes,
    ControllerParams,
    ControllerPlant,
    IdealPlant,
    Plant,
    RobotProfile,
    TiltAxes,
    VelocityLimits,
    get_profile,
    make_plant,
)
from cenav.embodiments.profiles import profile_to_dict

DT = 0.1
LIMITS = VelocityLimits(vx=2.0, vy=1.0, vyaw=2.0)


def _robot(**controller: object) -> RobotProfile:
    """A noiseless, sway-free robot whose controller has only the given features."""
    return RobotProfile(name="test", limits=LIMITS, radius=0.3,
                        controller=ControllerParams(**controller))  # type: ignore[arg-type]


def _run(plant: Plant, command: torch.Tensor, steps: int) -> torch.Tensor:
    """Velocities (steps, E, 3) under a constant command."""
    return torch.stack([plant.step(command, DT).velocity for _ in range(steps)])


def test_plant_follows_constant_command_to_gain_times_command_with_first_order_lag() -> None:
    tau = 0.3
    plant = ControllerPlant(
        _robot(time_constant=Axes(tau, tau, tau), tracking_gain=Axes(0.8, 0.9, 1.0)), 2
    )
    command = torch.tensor([[1.0, 0.5, 1.0], [-1.0, -0.5, -1.0]])
    v = _run(plant, command, 40)
    steady = command * torch.tensor([0.8, 0.9, 1.0])
    torch.testing.assert_close(v[-1], steady, atol=1e-4, rtol=0)
    # step 3 spans t in [0.2, 0.3] = [2 tau / 3, tau]: its mean lies between the first-order
    # responses 1 - exp(-t / tau) at both ends of the step
    frac = v[2] / steady
    assert torch.all(frac > 1 - math.exp(-0.2 / tau))
    assert torch.all(frac < 1 - math.exp(-0.3 / tau))


@pytest.mark.parametrize(("latency", "expected"), [(0.3, [0, 0, 0, 1, 1]),
                                                    (0.15, [0, 0.5, 1, 1, 1]),
                                                    (0.0, [1, 1, 1, 1, 1])])
def test_latency_delays_the_response_by_the_stated_time(latency: float,
                                                        expected: list[float]) -> None:
    plant = ControllerPlant(_robot(latency=latency), 1)
    v = _run(plant, torch.tensor([[1.0, 0.0, 0.0]]), 5)[:, 0, 0]
    torch.testing.assert_close(v, torch.tensor(expected, dtype=torch.float32))


def test_acceleration_limit_bounds_the_velocity_change_per_step() -> None:
    plant = ControllerPlant(_robot(accel_limit=Axes(1.0, 0.5, 2.0)), 1)
    v = _run(plant, torch.tensor([[2.0, -1.0, 2.0]]), 30)[:, 0]
    dv = (v[1:] - v[:-1]).abs()
    assert torch.all(dv <= torch.tensor([1.0, 0.5, 2.0]) * DT + 1e-5)
    # it still arrives: v_x reaches 2 m/s after 2 s at 1 m/s^2
    torch.testing.assert_close(v[-1], torch.tensor([2.0, -1.0, 2.0]))
    assert 0.95 < float(v[9, 0]) < 1.0  # ~1 m/s after 1 s


def test_commands_beyond_the_limits_are_clipped() -> None:
    plant = ControllerPlant(_robot(), 2)
    v = plant.step(torch.tensor([[10.0, -10.0, 10.0], [0.5, 0.2, -0.1]]), DT).velocity
    torch.testing.assert_close(v, torch.tensor([[2.0, -1.0, 2.0], [0.5, 0.2, -0.1]]))


def test_reset_mask_only_resets_the_masked_envs() -> None:
    profile = _robot(latency=0.1, time_constant=Axes(0.4, 0.4, 0.4))
    plant = ControllerPlant(profile, 4)
    command = torch.tensor([[1.0, 0.5, 0.5]]).repeat(4, 1)
    _run(plant, command, 20)
    before = plant.step(command, DT).velocity
    plant.reset(torch.tensor([True, False, True, False]))
    after = plant.step(command, DT).velocity
    fresh = ControllerPlant(profile, 4).step(command, DT).velocity
    torch.testing.assert_close(after[[0, 2]], fresh[[0, 2]])  # restarted from rest
    torch.testing.assert_close(after[[1, 3]], before[[1, 3]], atol=2e-3, rtol=0)  # kept going
    assert float(after[1, 0]) > 0.9


def test_same_seed_reproduces_noise_and_sway_and_other_seeds_differ() -> None:
    go2 = get_profile("go2")
    command = torch.tensor([[1.0, 0.3, 0.5]]).repeat(8, 1)
    a = _run(make_plant(go2, 8, seed=3), command, 20)
    b = _run(make_plant(go2, 8, seed=3), command, 20)
    c = _run(make_plant(go2, 8, seed=4), command, 20)
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert (a - c).abs().max() > 1e-3
    # envs differ from each other (per-env gait phase and noise)
    assert (a[:, 0] - a[:, 1]).abs().max() > 1e-3


def test_tilt_follows_acceleration_and_gait_sway_stays_within_its_amplitude() -> None:
    profile = _robot(time_constant=Axes(0.5, 0.5, 0.5), tilt_per_accel=TiltAxes(0.1, 0.1))
    plant = ControllerPlant(profile, 1)
    out = plant.step(torch.tensor([[1.0, 0.0, 0.0]]), DT)
    accel = float(out.velocity[0, 0]) / DT  # ~ mean acceleration over the first step
    assert out.tilt.shape == (1, 2)
    assert float(out.tilt[0, 1]) > 0.05 * accel  # pitches forward while accelerating
    assert abs(float(out.tilt[0, 0])) < 1e-6  # no lateral acceleration, no roll
    sway = ControllerPlant(_robot(sway_tilt=TiltAxes(0.05, 0.02)), 16)
    tilt = torch.stack([sway.step(torch.tensor([[1.0, 0, 0]]).repeat(16, 1), DT).tilt
                        for _ in range(30)])
    assert tilt[..., 0].abs().max() <= 0.05 + 1e-6 and tilt[..., 0].abs().max() > 0.03


def test_make_plant_accepts_a_name_a_profile_a_file_and_ideal(tmp_path) -> None:
    import yaml

    path = tmp_path / "bot.yaml"
    path.write_text(yaml.safe_dump(profile_to_dict(replace(get_profile("h1"), name="bot"))))
    plants = [make_plant("spot", 3), make_plant(get_profile("go2"), 3), make_plant(path, 3),
              make_plant(str(path), 3), make_plant("ideal", 3)]
    assert [p.name for p in plants] == ["spot", "go2", "bot", "bot", "ideal"]
    assert isinstance(plants[-1], IdealPlant)
    for p in plants:
        assert isinstance(p, Plant)
        out = p.step(torch.zeros(3, 3), DT)
        assert out.velocity.shape == (3, 3) and out.tilt.shape == (3, 2)
