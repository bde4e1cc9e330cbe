"""What a run folder's `report.json` says about its run: the suite it evaluated and the robot.

An evaluation's report (`cenav.eval.runner.EvalReport`, as `to_json` or as the service
worker's dump of every field) records the suite's name, version and checksum, the pairs per
level it was cut to, and the robot as it was given: a built-in name ("go2"), "ideal", or a
profile file path (a user robot reaches an evaluate job as `<jobs dir>/<id>/out/robot_<name>.yaml`).

A user world's suite is named "user:<world file name>" (`cenav.eval.user_suite`). The service
writes that world file (world.json, or world.npy) and `pairs.json` into the run folder; the
suite is rebuilt from them the way `EvalRequest.load_suite` built it (the robot's radius; a
grid's metres per cell from the report's "resolution"). A rebuilt suite must have the
checksum the report records, so the viewer never draws another suite's worlds or goals.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cenav.errors import ConfigError

if TYPE_CHECKING:
    from cenav.embodiments.robot import RobotProfile
    from cenav.eval.suite import Suite

__all__ = ["PAIRS_FILE", "REPORT_FILE", "USER_SUITE_PREFIX", "read_report", "report_suite", "robot_name", "run_robot_name"]

REPORT_FILE = "report.json"
PAIRS_FILE = "pairs.json"  # the pairs of a user world, beside it (workers/kinds.py)
USER_SUITE_PREFIX = "user:"  # suite name of a user world: "user:<world file name>"
_PROFILE_SUFFIXES = (".yaml", ".yml", ".json")  # a robot given as a profile file
_GRID_SUFFIXES = (".png", ".npy")  # a world given as an occupancy grid


def read_report(folder: Path) -> dict[str, Any]:
    """The parsed `folder/report.json`; ConfigError when it is missing, unreadable or not an object."""
    path = Path(folder) / REPORT_FILE
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"{folder}: evaluation trajectories without {REPORT_FILE}") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a JSON object")
    return data


def report_suite(folder: Path, report: Mapping[str, Any]) -> Suite:
    """The suite the run of `folder` evaluated, rebuilt from what `report` records.

    A built-in suite by name and version (cut to the report's `pairs_per_level`); a user
    world's suite ("user:<file>") from the world and pairs files in `folder`.

    Raises:
        ConfigError: the report names no suite, a file the user suite needs is missing, or
            the rebuilt suite's checksum is not the report's `suite_checksum`.
    """
    name = report.get("suite")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{folder}/{REPORT_FILE}: names no suite")
    if name.startswith(USER_SUITE_PREFIX):
        suite = _user_suite(Path(folder), report, name.removeprefix(USER_SUITE_PREFIX))
    else:
        suite = _builtin_suite(name, report.get("suite_version"), report.get("pairs_per_level"))
    expected = report.get("suite_checksum")
    if expected and suite.checksum != expected:
        raise ConfigError(f"{folder}: suite '{name}' rebuilt here (checksum {suite.checksum[:12]}) is not "
                          f"the one the run evaluated ({str(expected)[:12]})")
    return suite


def _builtin_suite(name: str, version: int | None, pairs_per_level: int | None) -> Suite:
    """`get_suite` of the SUITES entry with this suite name and version ("paper" v1 is the
    entry "paper-v1"), or of `name` itself; cut to `pairs_per_level` when set."""
    from cenav.eval.suite import SUITES, get_suite

    key = next((k for k, spec in SUITES.items() if spec.name == name and spec.version == version), name)
    suite = get_suite(key)
    return suite if pairs_per_level is None else suite.first_pairs(int(pairs_per_level))


def _user_suite(folder: Path, report: Mapping[str, Any], world_name: str) -> Suite:
    """`load_user_suite(folder/world_name, folder/pairs.json, radius, resolution)`: the user
    suite as `EvalRequest.load_suite` built it (radius of the report's robot)."""
    from cenav.eval.user_suite import load_user_suite

    if not world_name or Path(world_name).name != world_name:
        raise ConfigError(f"{folder}: user suite world {world_name!r} is not a file name")
    world, pairs = folder / world_name, folder / PAIRS_FILE
    for path in (world, pairs):
        if not path.is_file():
            raise ConfigError(f"{folder}: the user world suite '{USER_SUITE_PREFIX}{world_name}' needs "
                              f"{path.name} in the run folder")
    resolution = report.get("resolution")
    if world.suffix.lower() in _GRID_SUFFIXES and resolution is None:
        raise ConfigError(f"{folder}/{REPORT_FILE}: records no resolution [m/cell] for the grid world "
                          f"{world_name}, so its worlds cannot be rebuilt")
    return load_user_suite(world, pairs, _robot_radius(folder, report),
                           None if resolution is None else float(resolution))


def _robot_radius(folder: Path, report: Mapping[str, Any]) -> float:
    """Radius [m] of the report's robot: its profile's, or the ideal agent's (IDEAL_RADIUS)."""
    from cenav.eval.runner import IDEAL_RADIUS

    robot = report.get("robot")
    if not isinstance(robot, str) or not robot:
        raise ConfigError(f"{folder}/{REPORT_FILE}: names no robot (its radius decides a user suite)")
    profile = _robot_profile(folder, robot)
    return IDEAL_RADIUS if profile is None else float(profile.radius)


def _robot_profile(folder: Path, robot: str) -> RobotProfile | None:
    """The profile of `robot` as the report records it: None for "ideal"; a profile file at
    its recorded path, or by its file name in `folder` when that path is gone (the jobs
    folder moved); otherwise a built-in or stored robot by name."""
    from cenav.embodiments.profiles import get_profile, load_profile

    if robot == "ideal":
        return None
    path = Path(robot)
    if path.suffix.lower() in _PROFILE_SUFFIXES:
        return load_profile(path if path.is_file() else Path(folder) / path.name)
    return get_profile(robot)


def robot_name(folder: Path, report: Mapping[str, Any]) -> str:
    """The robot's name as a person knows it: the report's "robot_name", a built-in name as
    recorded, or the `name` of a profile file ("" when the report names no robot).

    A profile file that cannot be read is named by its file name, `robot_<name>.yaml` -> name.
    """
    if report.get("robot_name"):
        return str(report["robot_name"])
    robot = str(report.get("robot") or "")
    path = Path(robot)
    if path.suffix.lower() not in _PROFILE_SUFFIXES:
        return robot
    try:
        profile = _robot_profile(Path(folder), robot)
    except ConfigError:
        profile = None
    return profile.name if profile is not None else path.stem.removeprefix("robot_") or path.stem


def run_robot_name(folder: Path) -> str:
    """`robot_name` of the report in `folder`; "" without a report (a bare rollouts folder)."""
    folder = Path(folder)
    if not (folder / REPORT_FILE).is_file():
        return ""
    return robot_name(folder, read_report(folder))
