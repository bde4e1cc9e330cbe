"""Tracking-error protocol: calibration against Table tab:controller_details, invariants."""

from __future__ import annotations

from dataclasses import replace

import pytest

from cenav.embodiments import (
    PAPER_TRACKING_ERROR,
    Axes,
    ControllerParams,
    IdealPlant,
    RobotProfile,
    TrackingProtocol,
    get_profile,
    tracking_error,
)


@pytest.mark.parametrize("robot", ["go2", "spot", "magicdog", "h1", "hummingbird"])
def test_builtin_tracking_error_is_within_15_percent_of_the_paper(robot: str) -> None:
    result = tracking_error(robot)
    assert result.paper_m == PAPER_TRACKING_ERROR[robot]
    assert abs(result.error_m - result.paper_m) <= 0.15 * result.paper_m, result
    # a different seed measures the same controller: the calibration is not a seed artefact
    other = tracking_error(robot, seed=7)
    assert abs(other.error_m - result.paper_m) <= 0.15 * result.paper_m, other


def test_an_ideal_controller_has_zero_tracking_error() -> None:
    ideal = RobotProfile(name="perfect", limits=get_profile("go2").limits, radius=0.3)
    assert tracking_error(ideal, num_trials=16).error_m < 1e-5
    plant = IdealPlant(num_envs=16)
    result = tracking_error(plant)
    assert result.error_m < 1e-5 and result.num_trials == 16 and result.paper_m is None


def test_slower_response_gives_larger_tracking_error() -> None:
    base = get_profile("magicdog")

    def with_lag(tau: float) -> RobotProfile:
        return replace(base, controller=ControllerParams(time_constant=Axes(tau, tau, tau)))

    errors = [tracking_error(with_lag(t), num_trials=32).error_m for t in (0.1, 0.3, 0.6)]
    assert errors[0] < errors[1] < errors[2]


def test_the_result_is_deterministic_for_a_fixed_seed() -> None:
    a = tracking_error("go2", num_trials=32, seed=5)
    b = tracking_error("go2", num_trials=32, seed=5)
    c = tracking_error("go2", num_trials=32, seed=6)
    assert a == b and a.error_m != c.error_m


def test_the_protocol_defines_five_two_second_commands_over_ten_seconds() -> None:
    p = TrackingProtocol()
    assert (p.num_steps, p.steps_per_segment) == (100, 20)
    shorter = tracking_error("h1", num_trials=32, protocol=replace(p, duration=4.0))
    longer = tracking_error("h1", num_trials=32, protocol=replace(p, duration=20.0))
    assert shorter.error_m < longer.error_m  # drift accumulates with time


def test_a_robot_that_never_moves_scores_the_protocols_rest_error() -> None:
    """rest_error_m = (1/T) sum_t ||p_ideal(t)||: a plant with zero tracking gain (no noise,
    no sway) stays at the origin, so its error is exactly that; H1's paper value (1.56 m) is
    above H1's rest error (docs/DESIGN.md)."""
    base = get_profile("go2")
    still = replace(base, name="still", controller=ControllerParams(tracking_gain=Axes(0.0, 0.0, 0.0)))
    result = tracking_error(still, num_trials=32)
    assert result.error_m == pytest.approx(result.rest_error_m, rel=1e-6) and result.rest_error_m > 0.5
    h1 = tracking_error("h1")
    assert h1.rest_error_m < PAPER_TRACKING_ERROR["h1"]
    assert tracking_error("go2").rest_error_m > PAPER_TRACKING_ERROR["go2"]
