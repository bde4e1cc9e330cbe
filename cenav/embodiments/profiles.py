"""Robot profiles: the built-in five (cenav/embodiments/profiles/*.yaml) and user files.

A profile file (YAML or JSON) mirrors `RobotProfile`:

    name: myrobot
    radius: 0.3                       # [m]
    limits: {vx: 1.0, vy: 0.5, vyaw: 1.0}   # symmetric: vx in [-1.0, 1.0] [m/s, m/s, rad/s]
    # or (min, max) per axis, zero for an axis the robot lacks (differential drive):
    # limits: {vx: [-0.5, 1.0], vy: 0, vyaw: 1.0}
    controller:                       # optional; every key optional (default = ideal tracker)
      latency: 0.05                   # [s]
      time_constant: {vx: 0.2, vy: 0.2, vyaw: 0.15}
      ...                             # the other ControllerParams fields
    source: "where the numbers come from"

Loading refuses unknown keys, missing required fields, wrong types and out-of-range values
with a ConfigError naming the field, e.g. "profile field 'limits.vx' must be > 0, got -1".
A limit is a number s (the range (-s, s); >= 0, and > 0 for vx) or a pair [min, max] with
min <= 0 <= max (and max > 0 for vx: the robot must be able to drive forward).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import functools
import json
import math
import typing
from pathlib import Path
from typing import Any

import yaml

from cenav.embodiments.plant import AXIS_NAMES, VelocityLimits
from cenav.embodiments.ranges import check_profile_ranges
from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError

__all__ = [
    "BUILTIN_ORDER",
    "RobotProfile",
    "builtin_profiles",
    "get_profile",
    "load_profile",
    "profile_to_dict",
    "resolve_profile",
    "robot_label",
]

PROFILE_DIR = Path(__file__).parent / "profiles"
# Order of Table tab:controller_details.
BUILTIN_ORDER = ("go2", "spot", "magicdog", "h1", "hummingbird")

# Fields that must be strictly positive (the rest must be >= 0); fnmatch patterns on the path.
_POSITIVE = (
    "radius",
    "controller.accel_limit.*",
    "controller.tracking_gain.*",
    "controller.roll_threshold",
    "controller.pitch_threshold",
    "controller.substeps",
)
# Fields that may be infinite (YAML `.inf`, JSON `Infinity`).
_MAY_BE_INF = ("controller.accel_limit.*",)
# Fields that a file may leave out (the dataclass default applies).
_OPTIONAL = ("controller", "source")


_SHOWN = 60  # [chars] of a refused value in a message


def _shown(value: Any) -> str:
    """repr(value), cut to `_SHOWN` characters: a text file given as a profile printed whole."""
    text = repr(value)
    return text if len(text) <= _SHOWN else f"{text[:_SHOWN]}... ({len(text)} characters)"


def _matches(path: str, patterns: tuple[str, ...]) -> bool:
    return any(fnmatch.fnmatchcase(path, p) for p in patterns)


def _fail(path: str, message: str) -> ConfigError:
    return ConfigError(f"profile field '{path}' {message}")


def _number(value: Any, path: str, integer: bool) -> float | int:
    """Validate one scalar: type, finiteness and sign (see _POSITIVE, _MAY_BE_INF)."""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(path, f"must be {kind}, got {_shown(value)}")
    if integer and isinstance(value, float) and value.is_integer():
        value = int(value)  # 4.0 is the integer 4 (JSON Schema's "integer" admits it)
    if integer and not isinstance(value, int):
        raise _fail(path, f"must be {kind}, got {_shown(value)}")
    if math.isnan(value) or (math.isinf(value) and not _matches(path, _MAY_BE_INF)):
        raise _fail(path, f"must be finite, got {_shown(value)}")
    if _matches(path, _POSITIVE):
        if value <= 0:
            raise _fail(path, f"must be > 0, got {_shown(value)}")
    elif value < 0:
        raise _fail(path, f"must be >= 0, got {_shown(value)}")
    return int(value) if integer else float(value)


def _limit_axis(value: Any, path: str) -> float | tuple[float, float]:
    """One axis of `limits`: a number s (range (-s, s)) or a pair [min, max], min <= 0 <= max.
    vx must allow forward motion (s > 0, max > 0): time limits and rewards use it."""
    forward = path.endswith(".vx")
    if isinstance(value, list | tuple):
        if len(value) != 2:
            raise _fail(path, f"must be a number or a [min, max] pair, got {_shown(value)}")
        lo = _signed(value[0], f"{path}[0]")
        hi = _signed(value[1], f"{path}[1]")
        if lo > 0:
            raise _fail(path, f"min must be <= 0 (the robot must be able to stop), got {_shown(value)}")
        if hi < 0:
            raise _fail(path, f"max must be >= 0 (the robot must be able to stop), got {_shown(value)}")
        if forward and hi <= 0:
            raise _fail(path, f"max must be > 0 (forward motion), got {_shown(value)}")
        return (lo, hi)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(path, f"must be a number or a [min, max] pair, got {_shown(value)}")
    s = _signed(value, path)
    if forward and s <= 0:
        raise _fail(path, f"must be > 0, got {_shown(value)}")
    if s < 0:
        raise _fail(path, f"must be >= 0 (or a [min, max] pair), got {_shown(value)}")
    return s


def _signed(value: Any, path: str) -> float:
    """A finite number of either sign."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(path, f"must be a number, got {_shown(value)}")
    if not math.isfinite(value):
        raise _fail(path, f"must be finite, got {_shown(value)}")
    return float(value)


def _limits(data: Any, path: str) -> VelocityLimits:
    """`limits` mapping {vx, vy, vyaw} -> VelocityLimits (see `_limit_axis`)."""
    if not isinstance(data, dict):
        raise _fail(path, f"must be a mapping, got {_shown(data)}")
    for key in data:
        if key not in AXIS_NAMES:
            raise _fail(f"{path}.{key}", f"is unknown; known: {', '.join(AXIS_NAMES)}")
    for name in AXIS_NAMES:
        if name not in data:
            raise _fail(f"{path}.{name}", "is missing")
    vx, vy, vyaw = (_limit_axis(data[n], f"{path}.{n}") for n in AXIS_NAMES)
    return VelocityLimits(vx=vx, vy=vy, vyaw=vyaw)


def _build(cls: type, data: Any, prefix: str) -> Any:
    """Construct dataclass `cls` from mapping `data`, validating every field recursively."""
    if not isinstance(data, dict):
        where = f"profile field '{prefix}'" if prefix else "a profile"
        raise ConfigError(f"{where} must be a mapping, got {_shown(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            path = f"{prefix}.{key}" if prefix else str(key)
            raise _fail(path, f"is unknown; known: {', '.join(fields)}")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        path = f"{prefix}.{name}" if prefix else name
        if name not in data:
            optional = prefix.startswith("controller") or _matches(path, _OPTIONAL)
            has_default = f.default is not dataclasses.MISSING or (
                f.default_factory is not dataclasses.MISSING
            )
            if optional and has_default:
                continue
            raise _fail(path, "is missing")
        hint, value = hints[name], data[name]
        if hint is VelocityLimits:
            values[name] = _limits(value, path)
        elif dataclasses.is_dataclass(hint):
            values[name] = _build(hint, value, path)
        elif hint is str:
            if not isinstance(value, str):
                raise _fail(path, f"must be a string, got {_shown(value)}")
            values[name] = value
        else:
            values[name] = _number(value, path, integer=hint is int)
    return cls(**values)


def _profile_from_dict(data: Any) -> RobotProfile:
    profile = _build(RobotProfile, data, "")
    if not profile.name.strip():
        raise _fail("name", "must not be empty")
    check_profile_ranges(profile)  # physical ranges and a safe name (ranges.py)
    return profile


def load_profile(source: str | Path | dict[str, Any]) -> RobotProfile:
    """Load and validate a profile from a YAML/JSON file path or an already-parsed mapping.

    Raises:
        ConfigError: unreadable file, bad syntax, or a field that is unknown, missing, of
            the wrong type or out of range (the message names the field).
    """
    if isinstance(source, dict):
        return _profile_from_dict(source)
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read profile file '{path}': {exc.strerror}") from exc
    except UnicodeDecodeError:
        raise ConfigError(f"profile file '{path}' is not UTF-8 text (a profile is a YAML or JSON file)") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"profile file '{path}' is not valid YAML/JSON: {first}") from exc
    try:
        return _profile_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path.name}: {exc}") from exc


@functools.cache
def builtin_profiles() -> dict[str, RobotProfile]:
    """The built-in profiles by name, in the order of Table tab:controller_details."""
    loaded = {p.name: p for p in map(load_profile, sorted(PROFILE_DIR.glob("*.yaml")))}
    order = [n for n in BUILTIN_ORDER if n in loaded] + sorted(set(loaded) - set(BUILTIN_ORDER))
    return {n: loaded[n] for n in order}


def get_profile(name_or_path: str | Path) -> RobotProfile:
    """A built-in profile by name ("go2", ...), a robot of the local store by name
    (`cenav-cli robots add`, cenav/embodiments/user_profiles.py) or a profile file
    (.yaml/.yml/.json) by path.

    Raises:
        ConfigError: "unknown robot 'xyz'; known: go2, ..." or an invalid profile file.
    """
    from cenav.embodiments.user_profiles import find_user_profile, user_profiles

    builtins = builtin_profiles()
    key = str(name_or_path)
    if key in builtins:
        return builtins[key]
    stored = find_user_profile(key)
    if stored is not None:
        return stored
    path = Path(key)
    if path.suffix.lower() in (".yaml", ".yml", ".json") or path.exists():
        return load_profile(path)
    raise ConfigError(f"unknown robot '{key}'; known: {', '.join([*builtins, *user_profiles()])}, or a profile "
                      "file (.yaml/.json); a robot added to the service is known to its jobs only "
                      "(`cenav-cli robots add FILE --local` stores it for these commands)")


def robot_label(robot: str | Path) -> str:
    """The robot as a person names it: "ideal", or its profile's name (a profile file, e.g.
    a service user robot handed to its worker as `<job>/out/robot_<name>.yaml`, by the name
    inside it); `robot` as given when it names no readable profile."""
    try:
        profile = resolve_profile(robot)
    except ConfigError:
        return str(robot)
    return "ideal" if profile is None else profile.name


def resolve_profile(robot: str | Path | RobotProfile) -> RobotProfile | None:
    """The robot's profile (None for "ideal", the expert's circular agent); ConfigError on an
    unknown name or invalid file."""
    if isinstance(robot, RobotProfile):
        return robot
    if isinstance(robot, Path):
        return load_profile(robot)
    if robot == "ideal":
        return None
    return get_profile(robot)


def profile_to_dict(profile: RobotProfile) -> dict[str, Any]:
    """The profile as a plain mapping (the file format; inverse of load_profile): limits as
    {"vx": s | [min, max], ...}, a number for a symmetric axis."""
    data = dataclasses.asdict(profile)
    data["limits"] = profile.limits.to_document()
    return data
