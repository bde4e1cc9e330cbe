"""Velocity limits as (min, max) per axis: plants clip to the range, absent axes do not move,
and today's scalar profiles keep their meaning and their tracking errors."""

from __future__ import annotations

import pytest
import torch

from cenav.embodiments import (
    Axes,
    ControllerParams,
    ControllerPlant,
    IdealPlant,
    RobotProfile,
    VelocityLimits,
    builtin_profiles,
    load_profile,
    tracking_error,
)
from cenav.errors import ConfigError

DT = 0.1
# A differential-drive base: reverses at 0.5 m/s, drives at 1.0 m/s, cannot strafe.
DIFF_DRIVE = VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=(-1.0, 1.0))


def _diff_drive(**controller: object) -> RobotProfile:
    return RobotProfile(name="diffdrive", limits=DIFF_DRIVE, radius=0.3,
                        controller=ControllerParams(**controller))  # type: ignore[arg-type]


def test_a_scalar_limit_means_the_symmetric_range_and_a_pair_its_own_range() -> None:
    lim = VelocityLimits(1.5, 1.0, 1.57)
    assert lim.lower == (-1.5, -1.0, -1.57) and lim.upper == (1.5, 1.0, 1.57)
    assert lim.symmetric and lim.axes() == (1.5, 1.0, 1.57)
    assert DIFF_DRIVE.lower == (-0.5, 0.0, -1.0) and DIFF_DRIVE.upper == (1.0, 0.0, 1.0)
    assert not DIFF_DRIVE.symmetric and DIFF_DRIVE.present == (True, False, True)
    # the scalar accessors give the largest magnitude per axis, the forward speed its own
    assert (DIFF_DRIVE.vx, DIFF_DRIVE.vy, DIFF_DRIVE.vyaw, DIFF_DRIVE.forward) == (1.0, 0.0, 1.0, 1.0)
    assert VelocityLimits(vx=(-2.0, 1.0), vy=0, vyaw=1).vx == 2.0
    assert VelocityLimits(*DIFF_DRIVE.axes()) == DIFF_DRIVE
    assert repr(DIFF_DRIVE) == "VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=1.0)"


@pytest.mark.parametrize("bad", [(0.2, 1.0), (-1.0, -0.1), (1.0, -1.0), (-1.0,), -0.5,
                                 float("nan"), (float("-inf"), 1.0), True, "fast"])
def test_a_range_that_excludes_zero_or_is_not_finite_is_refused(bad: object) -> None:
    with pytest.raises(ConfigError, match="velocity limit vy"):
        VelocityLimits(vx=1.0, vy=bad, vyaw=1.0)  # type: ignore[arg-type]


def test_the_ideal_plant_clips_each_axis_to_its_range() -> None:
    plant = IdealPlant(3, limits=DIFF_DRIVE)
    cmd = torch.tensor([[-2.0, 1.0, 3.0], [2.0, -1.0, -3.0], [0.3, 0.4, -0.2]])
    v = plant.step(cmd, DT).velocity
    torch.testing.assert_close(v, torch.tensor([[-0.5, 0.0, 1.0], [1.0, 0.0, -1.0], [0.3, 0.0, -0.2]]))


def test_the_controller_plant_clips_commands_to_the_asymmetric_range() -> None:
    plant = ControllerPlant(_diff_drive(), 3)
    cmd = torch.tensor([[-2.0, 1.0, 3.0], [2.0, -1.0, -3.0], [-0.4, 0.4, 0.5]])
    v = plant.step(cmd, DT).velocity
    torch.testing.assert_close(v, torch.tensor([[-0.5, 0.0, 1.0], [1.0, 0.0, -1.0], [-0.4, 0.0, 0.5]]))


def test_an_axis_the_robot_lacks_never_moves_even_with_sway_and_noise_modelled_on_it() -> None:
    """The plant output itself: vy = 0 exactly, vx within [-0.5, 1.0], under random commands
    far outside the range, with lag, latency, acceleration limits, sway and noise."""
    robot = _diff_drive(
        latency=0.05, time_constant=Axes(0.2, 0.2, 0.15), accel_limit=Axes(2.0, 2.0, 4.0),
        tracking_gain=Axes(0.95, 0.9, 0.9), sway_amplitude=Axes(0.0, 0.1, 0.1),
        noise_std=Axes(0.0, 0.2, 0.1), noise_correlation_time=0.5,
    )
    plant = ControllerPlant(robot, 64, seed=3)
    g = torch.Generator().manual_seed(0)
    velocities = []
    for k in range(300):  # time loop; envs are batched
        if k % 10 == 0:
            cmd = (torch.rand(64, 3, generator=g) * 2 - 1) * 3.0  # up to 3 m/s, 3 rad/s
        velocities.append(plant.step(cmd, DT).velocity)
    v = torch.stack(velocities)
    assert bool((v[..., 1] == 0).all())
    assert float(v[..., 0].min()) >= -0.5 and float(v[..., 0].max()) <= 1.0
    assert float(v[..., 0].min()) < -0.4 and float(v[..., 0].max()) > 0.9  # it uses the range
    assert float(v[..., 2].std()) > 0  # the other axes keep their model (noise on vyaw)
    assert bool(torch.isfinite(plant.tilt).all())


def test_a_differential_drive_profile_file_builds_a_plant_and_a_tracking_error() -> None:
    profile = load_profile({"name": "diffdrive", "radius": 0.3,
                            "limits": {"vx": [-0.5, 1.0], "vy": 0, "vyaw": 1.0},
                            "controller": {"time_constant": {"vx": 0.2, "vy": 0.2, "vyaw": 0.2}}})
    assert profile.limits == DIFF_DRIVE
    result = tracking_error(profile, num_trials=32)
    # commands are drawn inside the range, so a lag-only controller lags but never saturates
    assert 0.0 < result.error_m < 0.2


# Tracking errors [m] of the built-in profiles measured on the code before (min, max)
# limits (seed 0, 256 trials); scalar limits must reproduce them bit for bit.
_BEFORE_RANGES = {
    "go2": 0.5212592482566833,
    "spot": 0.9715125560760498,
    "magicdog": 0.27896207571029663,
    "h1": 1.5614498853683472,
    "hummingbird": 0.19924113154411316,
}


def test_the_five_builtin_profiles_load_unchanged_with_the_same_tracking_errors() -> None:
    profiles = builtin_profiles()
    assert {n: p.limits.axes() for n, p in profiles.items()} == {
        "go2": (1.5, 1.0, 1.57), "spot": (1.6, 0.8, 1.0), "magicdog": (1.2, 0.6, 1.2),
        "h1": (1.0, 0.3, 1.0), "hummingbird": (1.5, 1.5, 1.57),
    }
    for name, error in _BEFORE_RANGES.items():  # five profiles, each batched over trials
        assert tracking_error(profiles[name]).error_m == error, name
