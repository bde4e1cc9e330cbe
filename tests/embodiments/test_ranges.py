"""Physical ranges of a profile: the built-ins pass, everything out of range is named."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from cenav.embodiments.profiles import builtin_profiles, load_profile, profile_to_dict
from cenav.embodiments.ranges import PROFILE_RANGES, check_profile_ranges
from cenav.errors import ConfigError


def _go2() -> dict[str, Any]:
    doc = profile_to_dict(builtin_profiles()["go2"])
    doc["limits"] = {"vx": 1.5, "vy": 1.0, "vyaw": 1.57}  # the file form, whatever the class holds
    return doc


def _set(doc: dict[str, Any], path: str, value: object) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    *parents, leaf = path.split(".")
    node = doc
    for key in parents:
        node = node.setdefault(key, {})
    node[leaf] = value
    return doc


def test_the_five_builtin_profiles_are_inside_every_range() -> None:
    profiles = builtin_profiles()
    assert len(profiles) == 5
    for profile in profiles.values():
        check_profile_ranges(profile)


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("radius", 50.0),
        ("limits.vx", 1e308),
        ("limits.vyaw", 100.0),
        ("controller.latency", 1e5),
        ("controller.substeps", 2000),
        ("controller.time_constant.vx", 1e6),
        ("controller.accel_limit.vy", 1e30),
        ("controller.tracking_gain.vyaw", 50.0),
        ("controller.noise_std.vx", 1e3),
        ("controller.noise_correlation_time", 1e9),
        ("controller.gait_frequency", 1e4),
        ("controller.sway_amplitude.vy", 10.0),
        ("controller.tilt_per_accel.roll", 5.0),
        ("controller.sway_tilt.pitch", 3.0),
        ("controller.roll_threshold", 10.0),
    ],
)
def test_a_number_out_of_its_physical_range_is_refused_naming_the_field(path: str, value: float) -> None:
    with pytest.raises(ConfigError, match=rf"profile field '{path}' must be"):
        load_profile(_set(_go2(), path, value))


@pytest.mark.parametrize("name", ["../../etc", "a/b", "x" * 100_000, "Go2", "", "a b", "robot\x00"])
def test_an_unsafe_name_is_refused(name: str) -> None:
    with pytest.raises(ConfigError, match="profile field 'name'"):
        load_profile(_set(_go2(), "name", name))


def test_an_infinite_acceleration_limit_means_none_and_is_accepted() -> None:
    profile = load_profile(_set(_go2(), "controller.accel_limit.vx", float("inf")))
    assert profile.controller.accel_limit.vx == float("inf")


def test_every_number_of_a_profile_has_a_range() -> None:
    patterns = [p for p, _, _ in PROFILE_RANGES]
    assert len(patterns) == len(set(patterns))
    check_profile_ranges(load_profile({"name": "bare", "radius": 0.3,
                                       "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}}))


@pytest.mark.parametrize(
    ("limit", "shown"),
    [(1500, "1500.0"), ([-1500, 1.0], "-1500.0"), ([-0.5, 7], "7.0"), ([-9, 9], "9.0")],
)
def test_an_out_of_range_limit_is_reported_as_written(limit: object, shown: str) -> None:
    with pytest.raises(ConfigError) as exc:
        load_profile(_set(_go2(), "limits.vx", limit))
    assert str(exc.value) == f"profile field 'limits.vx' must be in [-5, 5], got {shown}"
