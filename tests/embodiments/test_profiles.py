"""Profiles: the five built-ins, file round trips, and validation messages naming the field."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from cenav.embodiments import builtin_profiles, get_profile, load_profile
from cenav.embodiments.profiles import profile_to_dict
from cenav.errors import ConfigError


def _go2() -> dict[str, Any]:
    return copy.deepcopy(profile_to_dict(get_profile("go2")))


def test_the_five_builtin_profiles_load_in_table_order_with_sources() -> None:
    profiles = builtin_profiles()
    assert list(profiles) == ["go2", "spot", "magicdog", "h1", "hummingbird"]
    for p in profiles.values():
        assert p.source.strip()
        assert 0.1 < p.radius < 1.0
        assert p.limits.vx > 0 and p.limits.vy > 0 and p.limits.vyaw > 0
    assert profiles["spot"].limits.vx == 1.6  # Boston Dynamics specification


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_a_profile_round_trips_through_yaml_and_json_files(tmp_path: Path, suffix: str) -> None:
    data = _go2() | {"name": "mine"}
    path = tmp_path / f"mine{suffix}"
    path.write_text(json.dumps(data) if suffix == ".json" else yaml.safe_dump(data))
    loaded = get_profile(str(path))
    assert loaded == load_profile(data)
    assert profile_to_dict(loaded) == data


def test_controller_fields_may_be_omitted_and_default_to_an_ideal_tracker() -> None:
    p = load_profile({"name": "r", "radius": 0.2, "limits": {"vx": 1, "vy": 1, "vyaw": 1},
                      "controller": {"latency": 0.05}})
    assert p.controller.latency == 0.05
    assert p.controller.time_constant.vx == 0.0 and p.controller.tracking_gain.vyaw == 1.0


def _set(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    *parents, leaf = path.split(".")
    node = data
    for key in parents:
        node = node[key]
    if value is _DELETE:
        del node[leaf]
    else:
        node[leaf] = value
    return data


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("limits.vx", -1, "profile field 'limits.vx' must be > 0, got -1"),
        ("limits.vx", 0, "profile field 'limits.vx' must be > 0, got 0"),
        ("limits.vy", -0.5, "profile field 'limits.vy' must be >= 0 (or a [min, max] pair), got -0.5"),
        ("limits.vx", [0.2, 1.0], "profile field 'limits.vx' min must be <= 0"),
        ("limits.vy", [-1.0, -0.2], "profile field 'limits.vy' max must be >= 0"),
        ("limits.vx", [-0.5, 0.0], "profile field 'limits.vx' max must be > 0 (forward motion)"),
        ("limits.vx", [-0.5, 1.0, 2.0], "profile field 'limits.vx' must be a number or a [min, max] pair"),
        ("limits.vx", [-0.5, "fast"], "profile field 'limits.vx[1]' must be a number, got 'fast'"),
        ("limits.vyaw", [float("-inf"), 1.0], "profile field 'limits.vyaw[0]' must be finite"),
        ("limits.vz", 1.0, "profile field 'limits.vz' is unknown; known: vx, vy, vyaw"),
        ("radius", 0.0, "profile field 'radius' must be > 0, got 0.0"),
        ("limits.vy", _DELETE, "profile field 'limits.vy' is missing"),
        ("name", _DELETE, "profile field 'name' is missing"),
        ("radius", "big", "profile field 'radius' must be a number, got 'big'"),
        ("limits.vx", True, "profile field 'limits.vx' must be a number or a [min, max] pair, got True"),
        ("limits.vx", float("nan"), "profile field 'limits.vx' must be finite, got nan"),
        ("name", 3, "profile field 'name' must be a string, got 3"),
        ("controller.latency", -0.1, "profile field 'controller.latency' must be >= 0, got -0.1"),
        ("controller.noise_std.vy", -1.0,
         "profile field 'controller.noise_std.vy' must be >= 0, got -1.0"),
        ("controller.tracking_gain.vx", 0.0,
         "profile field 'controller.tracking_gain.vx' must be > 0, got 0.0"),
        ("controller.substeps", 2.5, "profile field 'controller.substeps' must be an integer"),
        ("controller.time_constant.vz", 0.1,
         "profile field 'controller.time_constant.vz' is unknown; known: vx, vy, vyaw"),
        ("controller.time_constant.vyaw", _DELETE,
         "profile field 'controller.time_constant.vyaw' is missing"),
        ("controller.foo", 1, "profile field 'controller.foo' is unknown"),
        ("colour", "red", "profile field 'colour' is unknown"),
        ("limits", [1, 2, 3], "profile field 'limits' must be a mapping"),
    ],
)
def test_a_bad_profile_is_refused_with_a_message_naming_the_field(path: str, value: Any,
                                                                  message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_profile(_set(_go2(), path, value))


def test_infinite_acceleration_limit_is_allowed_but_infinite_speed_limit_is_not() -> None:
    assert load_profile(_set(_go2(), "controller.accel_limit.vx", float("inf")))
    with pytest.raises(ConfigError, match=re.escape("'limits.vx' must be finite")):
        load_profile(_set(_go2(), "limits.vx", float("inf")))


def test_a_bad_file_is_refused_with_its_name_and_the_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_set(_go2(), "limits.vx", -1)))
    with pytest.raises(ConfigError, match=r"bad.yaml: profile field 'limits.vx' must be > 0"):
        get_profile(str(path))
    path.write_text("name: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML/JSON"):
        load_profile(path)
    with pytest.raises(ConfigError, match="cannot read profile file"):
        load_profile(tmp_path / "missing.yaml")


def test_an_unknown_robot_name_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=re.escape(
            "unknown robot 'xyz'; known: go2, spot, magicdog, h1, hummingbird")):
        get_profile("xyz")


def test_asymmetric_and_zero_limits_load_and_round_trip_through_a_file(tmp_path: Path) -> None:
    # differential drive: reverses at 0.5 m/s, drives at 1.0 m/s, no lateral axis
    data = _go2() | {"name": "diffdrive", "limits": {"vx": [-0.5, 1.0], "vy": 0, "vyaw": [-1.2, 1.2]}}
    p = load_profile(data)
    assert p.limits.lower == (-0.5, 0.0, -1.2) and p.limits.upper == (1.0, 0.0, 1.2)
    assert p.limits.present == (True, False, True)
    assert (p.limits.vx, p.limits.vy, p.limits.vyaw) == (1.0, 0.0, 1.2)  # largest magnitudes
    # a symmetric pair is written back as its scalar; zero as 0
    assert profile_to_dict(p)["limits"] == {"vx": [-0.5, 1.0], "vy": 0.0, "vyaw": 1.2}
    path = tmp_path / "diffdrive.yaml"
    path.write_text(yaml.safe_dump(profile_to_dict(p)))
    assert get_profile(str(path)) == p


def test_scalar_limits_of_todays_profiles_mean_the_symmetric_range() -> None:
    for p in builtin_profiles().values():
        lim = p.limits
        assert lim.symmetric and lim.lower == tuple(-v for v in lim.upper)
        assert lim.upper == (lim.vx, lim.vy, lim.vyaw)
        assert profile_to_dict(p)["limits"] == {"vx": lim.vx, "vy": lim.vy, "vyaw": lim.vyaw}


def test_a_text_file_given_as_a_profile_is_named_not_printed_whole(tmp_path: Path) -> None:
    from cenav.embodiments.profiles import load_profile

    text = tmp_path / "passwd"
    text.write_text("root:x:0:0:root:/root:/bin/bash\n" * 40)
    with pytest.raises(ConfigError) as err:
        load_profile(text)
    assert len(str(err.value)) < 200 and "(1281 characters)" in str(err.value), str(err.value)
