"""`cenav-cli sysid`: a profile from a CSV log or a MuJoCo robot; malformed input refused."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.embodiments.controller import ControllerPlant
from cenav.embodiments.plant import Axes, VelocityLimits
from cenav.embodiments.profiles import load_profile
from cenav.embodiments.robot import ControllerParams, RobotProfile
from cenav.embodiments.sysid import record_log, write_log_csv
from cenav.errors import ConfigError

runner = CliRunner()
TRUE = ControllerParams(latency=0.1, time_constant=Axes(0.2, 0.3, 0.15),
                        tracking_gain=Axes(0.9, 0.8, 1.0))


def test_sysid_from_a_csv_writes_a_loadable_profile_and_reports_the_fit(tmp_path: Path) -> None:
    csv = tmp_path / "log.csv"
    truth = RobotProfile("truth", VelocityLimits(1.5, 1.0, 1.57), 0.25, TRUE)
    write_log_csv(record_log(ControllerPlant(truth, 1), duration=20.0), csv)
    out = tmp_path / "found.yaml"
    result = runner.invoke(_app, ["sysid", "--csv", str(csv), "--like", "go2", "--name", "found",
                                  "--out", str(out), "--trials", "16", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    profile = load_profile(out)
    assert profile.name == "found" and profile.limits == load_profile(out).limits
    assert abs(profile.controller.latency - TRUE.latency) <= 0.021
    for axis in ("vx", "vy", "vyaw"):
        rms = report["velocity_rms"][axis]
        assert rms["after"] < rms["before"]
    assert report["tracking_error_m"]["identified"] > 0
    assert report["tracking_error_m"]["source"] is None


def test_sysid_from_the_mujoco_hummingbird_reports_both_tracking_errors(tmp_path: Path) -> None:
    out = tmp_path / "bird.yaml"
    result = runner.invoke(_app, ["sysid", "--mujoco", "hummingbird", "--duration", "20",
                                  "--name", "bird", "--out", str(out), "--trials", "16",
                                  "--source-trials", "2", "--log-out", str(tmp_path / "log.csv"),
                                  "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["tracking_error_m"]["source"] > 0
    assert load_profile(out).limits.vx == 1.5
    assert (tmp_path / "log.csv").read_text().startswith("timestamp,cmd_vx")


@pytest.mark.parametrize(("args", "message"), [
    ([], "give exactly one of --csv FILE or --mujoco ROBOT"),
    (["--csv", "x.csv"], "--csv needs --like ROBOT"),
    (["--mujoco", "spot"], "unknown MuJoCo robot 'spot'"),
])
def test_sysid_refuses_bad_arguments(args: list[str], message: str) -> None:
    result = runner.invoke(_app, ["sysid", "--name", "n", *args])
    assert isinstance(result.exception, ConfigError)
    assert message in str(result.exception)


def test_a_malformed_csv_is_one_error_line_naming_row_and_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("timestamp,cmd_vx,cmd_vy,cmd_vyaw,x,y,yaw\n0,0,0,0,0,0,0\n0.1,0,0,nan,0,0,0\n")
    proc = subprocess.run(
        [sys.executable, "-c", "from cenav.cli.main import app; app()", "sysid", "--csv", str(bad),
         "--like", "go2", "--name", "n"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: sysid CSV {bad}: row 2, column 'cmd_vyaw': not a finite number ('nan')"
    ]
