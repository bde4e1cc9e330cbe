"""Physical ranges of a robot profile: every number bounded, the name a safe identifier.

`load_profile` checks types and signs; `check_profile_ranges` then bounds every number to
a range a real robot can have, so that a profile can neither describe an impossible robot
nor make the simulator allocate or loop without bound (`substeps`, `latency` size the
plant's delay line and sub-step loop). The ranges admit the five built-in profiles with a
margin of at least 2x; the service applies the same check to `POST /api/robots`.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import math
import re
import typing
from collections.abc import Iterator
from typing import Any

from cenav.embodiments.robot import ControllerParams, RobotProfile
from cenav.errors import ConfigError

__all__ = [
    "MAX_SOURCE_CHARS",
    "PROFILE_RANGES",
    "ROBOT_NAME_PATTERN",
    "check_profile_name",
    "check_profile_ranges",
    "profile_json_schema",
]

# A robot name becomes part of file paths and job specs: lower-case letters, digits, _ and -.
ROBOT_NAME_PATTERN = r"^[a-z0-9_-]{1,64}$"
MAX_SOURCE_CHARS = 4000  # the `source` note of a profile [characters]

_PI = math.pi
# (lo, hi) per profile field, fnmatch patterns on the field's path, first match wins; both
# ends inclusive. Built-in extremes in the comments (cenav/embodiments/profiles/*.yaml).
PROFILE_RANGES: tuple[tuple[str, float, float], ...] = (
    ("radius", 0.05, 2.0),  # [m] built-ins 0.25-0.30
    ("limits.vx", -5.0, 5.0),  # [m/s] built-ins |vx| <= 1.6
    ("limits.vy", -5.0, 5.0),  # [m/s] built-ins |vy| <= 1.5
    ("limits.vyaw", -2 * _PI, 2 * _PI),  # [rad/s] built-ins |vyaw| <= 1.57
    ("controller.latency", 0.0, 1.0),  # [s] built-ins <= 0.15
    ("controller.time_constant.*", 0.0, 5.0),  # [s] built-ins <= 1.0
    ("controller.accel_limit.*", 0.01, math.inf),  # [m/s^2, rad/s^2] built-ins <= 6; inf = none
    ("controller.tracking_gain.*", 0.01, 2.0),  # [-] built-ins 0.2-1.0
    ("controller.sway_amplitude.*", 0.0, 1.0),  # [m/s, rad/s] built-ins <= 0.2
    ("controller.gait_frequency", 0.0, 10.0),  # [Hz] built-ins <= 2.2
    ("controller.noise_std.*", 0.0, 2.0),  # [m/s, rad/s] built-ins <= 0.397
    ("controller.noise_correlation_time", 0.0, 10.0),  # [s] built-ins <= 2.0
    ("controller.tilt_per_accel.*", 0.0, 1.0),  # [rad/(m/s^2)] built-ins <= 0.1
    ("controller.sway_tilt.*", 0.0, 0.5),  # [rad] built-ins <= 0.05
    ("controller.roll_threshold", 0.01, _PI / 2),  # [rad] built-ins <= 0.35
    ("controller.pitch_threshold", 0.01, _PI / 2),  # [rad] built-ins <= 0.35
    ("controller.substeps", 1, 32),  # [-] built-ins 4
)
# Above this finite value an acceleration limit must be written as `.inf` (no limit).
_MAX_FINITE_ACCEL = 100.0  # [m/s^2, rad/s^2]


def _fail(path: str, message: str) -> ConfigError:
    return ConfigError(f"profile field '{path}' {message}")


def _limit_values(limits: object) -> Iterator[tuple[str, float]]:
    """(path, value) of every velocity-limit bound: hi, then lo of each axis's range, or
    the one symmetric magnitude. hi first: a symmetric limit s, the range (-s, s), out of
    range is reported as the s the profile wrote (1500, not -1500)."""
    for axis in ("vx", "vy", "vyaw"):
        rng = getattr(limits, "range", None)
        if callable(rng):
            lo, hi = rng(axis)
            for bound in (hi, lo):
                yield f"limits.{axis}", float(bound)
        else:
            yield f"limits.{axis}", float(getattr(limits, axis))


def _numbers(obj: object, prefix: str) -> Iterator[tuple[str, float]]:
    """(path, value) of every number of dataclass `obj`, recursively."""
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        path = f"{prefix}.{f.name}"
        if dataclasses.is_dataclass(value):
            yield from _numbers(value, path)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            yield path, value


def _range_of(path: str) -> tuple[float, float]:
    for pattern, lo, hi in PROFILE_RANGES:
        if fnmatch.fnmatchcase(path, pattern):
            return lo, hi
    raise _fail(path, "has no physical range defined (cenav/embodiments/ranges.py)")


def check_profile_name(name: str) -> None:
    """ConfigError unless `name` matches ROBOT_NAME_PATTERN (it becomes part of file paths)."""
    if not re.fullmatch(ROBOT_NAME_PATTERN, name):
        shown = name if len(name) <= 80 else name[:80] + "..."
        raise _fail("name", f"must be 1-64 characters of a-z, 0-9, '_' or '-', got {shown!r}")


def check_profile_ranges(profile: RobotProfile) -> None:
    """Refuse a profile with a number outside its physical range or an unsafe name.

    Raises:
        ConfigError: naming the field, e.g. "profile field 'controller.substeps' must be in
            [1, 32], got 2000".
    """
    check_profile_name(profile.name)
    if len(profile.source) > MAX_SOURCE_CHARS:
        raise _fail("source", f"must be at most {MAX_SOURCE_CHARS} characters, got {len(profile.source)}")
    values = [("radius", float(profile.radius)), *_limit_values(profile.limits),
              *_numbers(profile.controller, "controller")]
    for path, value in values:
        lo, hi = _range_of(path)
        if math.isnan(value) or not lo <= value <= hi:
            raise _fail(path, f"must be in [{lo:g}, {hi:g}], got {value!r}")
        if path.startswith("controller.accel_limit.") and _MAX_FINITE_ACCEL < value < math.inf:
            raise _fail(path, f"must be at most {_MAX_FINITE_ACCEL:g} (or .inf for no limit), got {value!r}")


def _number_schema(path: str, integer: bool = False) -> dict[str, Any]:
    lo, hi = _range_of(path)
    if path.startswith("controller.accel_limit."):
        hi = _MAX_FINITE_ACCEL  # JSON has no infinity; `.inf` / `Infinity` is accepted too
    return {"type": "integer" if integer else "number", "minimum": lo, "maximum": hi}


def _limit_schema(axis: str) -> dict[str, Any]:
    """A number s (range (-s, s)) or a [min, max] pair with min <= 0 <= max; vx must allow
    forward motion (s > 0, max > 0)."""
    lo, hi = _range_of(f"limits.{axis}")
    top: dict[str, Any] = {"type": "number", "maximum": hi}
    top |= {"exclusiveMinimum": 0} if axis == "vx" else {"minimum": 0}
    pair = {"type": "array", "minItems": 2, "maxItems": 2,
            "prefixItems": [{"type": "number", "minimum": lo, "maximum": 0}, top],
            "items": False}
    return {"anyOf": [top, pair]}


def _object_schema(cls: type, prefix: str, required: bool) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}"
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            props[f.name] = _object_schema(hint, path, required=True)  # type: ignore[arg-type]
        else:
            props[f.name] = _number_schema(path, integer=hint is int)
    schema: dict[str, Any] = {"type": "object", "properties": props, "additionalProperties": False}
    if required:
        schema["required"] = list(props)
    return schema


def profile_json_schema() -> dict[str, Any]:
    """JSON Schema (2020-12) of a profile document as `load_profile` accepts it: the
    fields, their types and the ranges above (the API's `POST /api/robots` body)."""
    return {
        "title": "RobotProfileDocument",
        "type": "object",
        "additionalProperties": False,
        "required": ["name", "radius", "limits"],
        "properties": {
            "name": {"type": "string", "pattern": ROBOT_NAME_PATTERN},
            "radius": _number_schema("radius"),
            "limits": {"type": "object", "additionalProperties": False, "required": ["vx", "vy", "vyaw"],
                       "properties": {a: _limit_schema(a) for a in ("vx", "vy", "vyaw")}},
            "controller": _object_schema(ControllerParams, "controller", required=False),
            "source": {"type": "string", "maxLength": MAX_SOURCE_CHARS},
        },
    }
