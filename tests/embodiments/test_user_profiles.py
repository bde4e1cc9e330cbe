"""The local profile store of `cenav-cli robots add`: save, find by name, list; unsafe names
never reach a path."""

from __future__ import annotations

from pathlib import Path

import pytest

from cenav.embodiments import get_profile, load_profile
from cenav.embodiments.user_profiles import find_user_profile, save_user_profile, user_profiles
from cenav.errors import ConfigError

DIFF_DRIVE = {"name": "diffdrive", "radius": 0.3, "limits": {"vx": [-0.5, 1.0], "vy": 0, "vyaw": 1.0}}


@pytest.fixture
def store(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    folder = tmp_path / "robots"
    monkeypatch.setenv("CENAV_ROBOTS_DIR", str(folder))
    return folder


def test_a_saved_robot_is_found_by_name_by_get_profile(store: Path) -> None:
    profile = load_profile(DIFF_DRIVE)
    path = save_user_profile(profile)
    assert path == store / "diffdrive.yaml"
    assert find_user_profile("diffdrive") == profile == get_profile("diffdrive")
    assert user_profiles() == ["diffdrive"]
    with pytest.raises(ConfigError, match=r"unknown robot 'other'; known: go2, .*, hummingbird, diffdrive"):
        get_profile("other")


def test_names_that_are_not_identifiers_are_never_looked_up_as_paths(store: Path, tmp_path: Path) -> None:
    (tmp_path / "secret.yaml").write_text("name: secret")
    assert find_user_profile("../secret") is None and find_user_profile("a/b") is None
    assert user_profiles() == []  # the store does not exist yet: nothing listed


def test_a_builtin_name_still_means_the_builtin(store: Path) -> None:
    save_user_profile(load_profile(DIFF_DRIVE | {"name": "mygo2"}))
    assert get_profile("go2").limits.vx == 1.5
