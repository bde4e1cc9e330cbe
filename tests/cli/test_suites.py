"""`cenav-cli suite check` and the error paths of `suite calibrate` / `dwa tune`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.embodiments import get_profile
from cenav.embodiments.profiles import profile_to_dict

runner = CliRunner()


def test_suite_check_finds_every_v2_pair_passable_for_each_built_in_robot() -> None:
    for robot in ("go2", "spot"):
        result = runner.invoke(_app, ["suite", "check", "--robot", robot, "--json"])
        assert result.exit_code == 0, result.output
        payload = json.loads(result.output)
        assert payload["version"] == 2 and payload["warning"] is None
        assert [lv["passable"] for lv in payload["levels"]] == [1.0, 1.0, 1.0, 1.0]


def test_suite_check_shows_the_v1_wall_and_warns_for_a_robot_wider_than_the_selection(tmp_path: Path) -> None:
    v1 = json.loads(runner.invoke(_app, ["suite", "check", "--robot", "spot", "--suite", "paper-v1", "--json"]).output)
    assert v1["levels"][3]["passable"] == 0.0  # suite v1: N_o = 700 closed to Spot
    wide = tmp_path / "wide.json"
    wide.write_text(json.dumps(profile_to_dict(get_profile("go2")) | {"name": "wide", "radius": 0.45}))
    result = runner.invoke(_app, ["suite", "check", "--robot", str(wide), "--json"])
    assert result.exit_code == 0, result.output
    assert "wider" in json.loads(result.output)["warning"]


def test_bad_input_is_one_error_line_and_status_2() -> None:
    for args in (["suite", "check", "--robot", "nobody"], ["suite", "check", "--robot", "go2", "--suite", "nope"],
                 ["dwa", "tune", "--robot", "go2", "--pairs", "0"],
                 ["dwa", "tune", "--robot", "h1", "--caps", "none,fast"],
                 ["dwa", "tune", "--robot", "h1", "--margins", "0.1,0.1"],
                 ["dwa", "tune", "--robot", "h1", "--margins", "-0.2"]):
        proc = subprocess.run([sys.executable, "-c", "from cenav.cli.main import app; app()", *args],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = [x for x in proc.stderr.strip().splitlines() if x]
        assert len(lines) == 1 and lines[0].startswith("error:"), proc.stderr
