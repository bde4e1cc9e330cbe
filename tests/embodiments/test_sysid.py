"""System identification: it recovers a known plant, and refuses malformed CSV logs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cenav.embodiments.controller import ControllerPlant
from cenav.embodiments.plant import Axes, VelocityLimits
from cenav.embodiments.robot import ControllerParams, RobotProfile
from cenav.embodiments.sysid import (
    CSV_COLUMNS,
    CommandLog,
    identify,
    read_log_csv,
    record_log,
    write_log_csv,
)
from cenav.embodiments.tracking import tracking_error
from cenav.errors import ConfigError

LIMITS = VelocityLimits(1.0, 0.5, 1.5)
TRUE = ControllerParams(latency=0.1, time_constant=Axes(0.2, 0.3, 0.15),
                        tracking_gain=Axes(0.9, 0.8, 1.0))


def plant_log(params: ControllerParams, seconds: float, seed: int = 0) -> CommandLog:
    """A log of a ControllerPlant under the protocol's random 2 s commands."""
    plant = ControllerPlant(RobotProfile("truth", LIMITS, 0.3, params), 1, seed=seed)
    return record_log(plant, duration=seconds, seed=seed)


def test_identify_recovers_the_parameters_of_a_known_plant() -> None:
    result = identify(plant_log(TRUE, 40.0), "found", LIMITS, 0.3)
    c = result.profile.controller
    assert abs(c.latency - 0.1) <= 0.021
    for got, want in zip((c.time_constant.vx, c.time_constant.vy, c.time_constant.vyaw),
                         (0.2, 0.3, 0.15), strict=True):
        assert abs(got - want) <= 0.05
    for got, want in zip((c.tracking_gain.vx, c.tracking_gain.vy, c.tracking_gain.vyaw),
                         (0.9, 0.8, 1.0), strict=True):
        assert abs(got - want) <= 0.05
    for before, after in zip(result.rms_before, result.rms_after, strict=True):
        assert after < 0.2 * before
    # the identified plant tracks like the true one under the same protocol
    truth = tracking_error(RobotProfile("truth", LIMITS, 0.3, TRUE), num_trials=64)
    found = tracking_error(result.profile, num_trials=64)
    assert abs(found.error_m - truth.error_m) <= 0.2 * truth.error_m


def test_a_log_survives_a_csv_round_trip(tmp_path: Path) -> None:
    log = plant_log(TRUE, 3.0)
    write_log_csv(log, tmp_path / "log.csv")
    back = read_log_csv(tmp_path / "log.csv")
    assert np.allclose(back.time, log.time) and np.allclose(back.pose, log.pose, atol=1e-6)
    assert np.allclose(back.command, log.command, atol=1e-6)


def _csv(tmp_path: Path, header: list[str], rows: list[list[str]]) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
    return path


GOOD = [["0.0", "0.5", "0", "0", "0", "0", "0"], ["0.1", "0.5", "0", "0", "0.05", "0", "0"],
        ["0.2", "0.5", "0", "0", "0.1", "0", "0"]]


def test_a_csv_without_a_column_is_refused_naming_the_column(tmp_path: Path) -> None:
    header = [c for c in CSV_COLUMNS if c != "yaw"]
    path = _csv(tmp_path, header, [r[:-1] for r in GOOD])
    with pytest.raises(ConfigError, match="missing column 'yaw'"):
        read_log_csv(path)


def test_a_csv_with_time_going_back_is_refused_naming_row_and_column(tmp_path: Path) -> None:
    rows = [GOOD[0], GOOD[2], GOOD[1]]
    with pytest.raises(ConfigError, match=r"row 3, column 'timestamp'.*not after"):
        read_log_csv(_csv(tmp_path, list(CSV_COLUMNS), rows))


@pytest.mark.parametrize("value", ["nan", "", "fast", "inf"])
def test_a_csv_with_a_non_finite_value_is_refused_naming_row_and_column(
        tmp_path: Path, value: str) -> None:
    rows = [list(r) for r in GOOD]
    rows[1][4] = value  # column x of data row 2
    with pytest.raises(ConfigError, match="row 2, column 'x': not a finite number"):
        read_log_csv(_csv(tmp_path, list(CSV_COLUMNS), rows))


def test_a_log_shorter_than_a_second_is_refused() -> None:
    log = CommandLog(np.array([0.0, 0.1, 0.2]), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="at least 1 s"):
        identify(log, "x", LIMITS, 0.3)


def test_identify_keeps_an_absent_axis_at_rest() -> None:
    diff_drive = VelocityLimits(1.0, 0.0, 1.5)
    log = plant_log(TRUE, 20.0)
    log = CommandLog(log.time, log.command * np.array([1.0, 0.0, 1.0]), log.pose)
    result = identify(log, "dd", diff_drive, 0.3)
    assert result.profile.controller.noise_std.vy == 0.0 and result.rms_after[1] == 0.0
    assert math.isfinite(result.profile.controller.latency)
