"""The local profile store: robots added with `cenav-cli robots add` while no service runs.

One YAML file per robot, `<dir>/<name>.yaml`, in `$CENAV_ROBOTS_DIR` (default
`~/.cenav/robots`). `get_profile(name)` finds them after the built-ins, so the library
commands (`adapt`, `eval`, `tracking-error`) take `--robot <name>` for them too. Names are
checked against `ROBOT_NAME_PATTERN` before they touch a path.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

from cenav.embodiments.ranges import ROBOT_NAME_PATTERN, check_profile_name
from cenav.embodiments.robot import RobotProfile

__all__ = ["ROBOTS_DIR_ENV", "find_user_profile", "save_user_profile", "user_profile_dir", "user_profiles"]

ROBOTS_DIR_ENV = "CENAV_ROBOTS_DIR"


def user_profile_dir() -> Path:
    """`$CENAV_ROBOTS_DIR`, else ~/.cenav/robots (it need not exist)."""
    raw = os.environ.get(ROBOTS_DIR_ENV, "").strip()
    return Path(raw).expanduser() if raw else Path.home() / ".cenav" / "robots"


def save_user_profile(profile: RobotProfile, directory: Path | None = None) -> Path:
    """Write `profile` to the store (replacing a robot of the same name); returns its file."""
    from cenav.embodiments.profiles import profile_to_dict

    check_profile_name(profile.name)
    folder = directory or user_profile_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{profile.name}.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(profile_to_dict(profile), sort_keys=False))
    tmp.replace(path)  # atomic: a reader never sees half a file
    return path


def find_user_profile(name: str, directory: Path | None = None) -> RobotProfile | None:
    """The stored robot `name`, or None (also for a name that is not a safe identifier).

    Raises:
        ConfigError: the stored file is no longer a valid profile (naming file and field).
    """
    from cenav.embodiments.profiles import load_profile

    if not re.fullmatch(ROBOT_NAME_PATTERN, name):
        return None
    path = (directory or user_profile_dir()) / f"{name}.yaml"
    return load_profile(path) if path.is_file() else None


def user_profiles(directory: Path | None = None) -> list[str]:
    """Names of the stored robots, sorted."""
    folder = directory or user_profile_dir()
    if not folder.is_dir():
        return []
    return sorted(p.stem for p in folder.glob("*.yaml") if re.fullmatch(ROBOT_NAME_PATTERN, p.stem))
