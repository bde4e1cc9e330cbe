"""`cenav-cli robots` and `cenav-cli tracking-error`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.embodiments import get_profile
from cenav.embodiments.profiles import profile_to_dict
from cenav.errors import ConfigError

runner = CliRunner()


def test_robots_lists_the_five_profiles_with_measured_and_paper_errors() -> None:
    result = runner.invoke(_app, ["robots", "--json", "--local"])  # whatever a service on :8765 holds
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)["robots"]
    assert [r["name"] for r in rows] == ["go2", "spot", "magicdog", "h1", "hummingbird"]
    for r in rows:
        assert abs(r["relative_to_paper"]) <= 0.15
        assert r["limits"]["vx"] > 0 and r["radius_m"] > 0
    table = runner.invoke(_app, ["robots", "--local"])
    assert table.exit_code == 0 and "hummingbird" in table.output and "1.56" in table.output


def test_tracking_error_measures_one_robot_or_a_profile_file(tmp_path: Path) -> None:
    result = runner.invoke(_app, ["tracking-error", "--robot", "h1", "--json", "--trials", "64"])
    assert result.exit_code == 0, result.output
    row = json.loads(result.output)
    assert row["name"] == "h1" and row["paper_tracking_error_m"] == 1.56
    assert row["at_rest_error_m"] < 1.56  # H1's paper value is above the error of a robot at rest
    table = runner.invoke(_app, ["tracking-error", "--robot", "h1", "--trials", "64"])
    assert "h1: the paper's 1.56 m is above the error of a robot at rest" in table.output
    quiet = runner.invoke(_app, ["tracking-error", "--robot", "go2", "--trials", "64"])
    assert "robot at rest" not in quiet.output  # go2's 0.52 m is below its rest error
    path = tmp_path / "bot.json"
    path.write_text(json.dumps(profile_to_dict(get_profile("go2")) | {"name": "bot"}))
    custom = runner.invoke(_app, ["tracking-error", "--profile", str(path), "--json"])
    assert custom.exit_code == 0, custom.output
    assert json.loads(custom.output)["paper_tracking_error_m"] is None


def test_unknown_robot_and_bad_profile_are_config_errors(tmp_path: Path) -> None:
    result = runner.invoke(_app, ["tracking-error", "--robot", "xyz"])
    assert isinstance(result.exception, ConfigError)
    assert "unknown robot 'xyz'; known: go2, spot" in str(result.exception)
    bad = tmp_path / "bad.yaml"
    data = profile_to_dict(get_profile("go2"))
    data["limits"]["vx"] = -1
    bad.write_text(yaml.safe_dump(data))
    result = runner.invoke(_app, ["tracking-error", "--profile", str(bad)])
    assert "profile field 'limits.vx' must be > 0, got -1" in str(result.exception)


def test_the_console_script_prints_one_line_and_exits_2_on_an_unknown_robot() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "from cenav.cli.main import app; app()",
         "tracking-error", "--robot", "xyz"],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: unknown robot 'xyz'; known: go2, spot, magicdog, h1, hummingbird, or a profile file "
        "(.yaml/.json); a robot added to the service is known to its jobs only (`cenav-cli robots add FILE "
        "--local` stores it for these commands)"
    ]


def test_robots_lists_the_robots_the_service_holds_and_add_says_when_it_replaced_one(
    idle_api, tmp_path: Path
) -> None:
    doc = profile_to_dict(get_profile("go2")) | {"name": "cart"}
    file = tmp_path / "cart.yaml"
    file.write_text(yaml.safe_dump(doc))
    with idle_api(tmp_path / "data") as api:
        first = runner.invoke(_app, ["robots", "add", str(file), "--server", api.url])
        again = runner.invoke(_app, ["robots", "add", str(file), "--server", api.url])
        listed = runner.invoke(_app, ["robots", "--json", "--trials", "8", "--server", api.url])
    assert first.exit_code == 0 and first.output.startswith("added robot 'cart' on the service"), first.output
    assert again.exit_code == 0 and again.output.startswith("replaced robot 'cart' on the service"), again.output
    rows = json.loads(listed.output)["robots"]
    assert [r["name"] for r in rows][-1] == "cart" and rows[-1]["where"] == "service"
    assert {r["where"] for r in rows[:-1]} == {"built-in"}  # every row says where it lives
    assert rows[-1]["radius_m"] == get_profile("go2").radius


def test_a_local_and_a_service_robot_of_one_name_are_both_listed_with_a_note(
    idle_api, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The service's robot used to be hidden behind the local one of its name, though it is the
    one the service's jobs use."""
    monkeypatch.setenv("CENAV_ROBOTS_DIR", str(tmp_path / "robots"))
    doc = profile_to_dict(get_profile("go2")) | {"name": "cart"}
    service, mine = tmp_path / "service.yaml", tmp_path / "mine.yaml"
    service.write_text(yaml.safe_dump(doc | {"radius": 0.4}))
    mine.write_text(yaml.safe_dump(doc | {"radius": 0.5}))
    with idle_api(tmp_path / "data") as api:
        assert runner.invoke(_app, ["robots", "add", str(service), "--server", api.url]).exit_code == 0
        assert runner.invoke(_app, ["robots", "add", str(mine), "--local"]).exit_code == 0
        listed = runner.invoke(_app, ["robots", "--json", "--trials", "8", "--server", api.url])
        shown = runner.invoke(_app, ["robots", "--trials", "8", "--server", api.url])
    carts = [(r["where"], r["radius_m"]) for r in json.loads(listed.output)["robots"] if r["name"] == "cart"]
    assert carts == [("local", 0.5), ("service", 0.4)]
    assert ("cart: the local store's profile (radius 0.50 m) and the service's (radius 0.40 m) share the name; "
            "library commands use the local one, jobs on the service the service's") in shown.output, shown.output
