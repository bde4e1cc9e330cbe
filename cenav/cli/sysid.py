"""`cenav-cli sysid`: identify a fast plant (a robot profile) from a command/odometry log.

The log comes from a MuJoCo robot (`--mujoco go2`, recorded here for `--duration` s) or a
CSV a user brings (`--csv FILE`, columns timestamp, cmd_vx, cmd_vy, cmd_vyaw, x, y, yaw; the
limits and radius then come from `--like`). The fit is cenav/embodiments/sysid.py; the
profile is written to `--out` (load it with `--robot FILE`, register it with `robots add`).
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from cenav.cli.checks import check_seed
from cenav.cli.output import emit_json, table_console
from cenav.errors import ConfigError

__all__ = ["register"]


def _check_output(flag: str, path: Path | None) -> None:
    """Make `path`'s folder now (as other commands do for their outputs), so that a path that
    cannot be written is refused before minutes of recording and fitting, not after."""
    if path is None:
        return
    if path.is_dir():
        raise ConfigError(f"{flag} {path} is a folder; give a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot make its folder ({exc.strerror or exc})") from None


def sysid_cmd(
    name: Annotated[str, typer.Option(help="Name of the identified robot profile.")],
    csv: Annotated[Path | None, typer.Option("--csv", help="Command/odometry CSV log.")] = None,
    mujoco: Annotated[str | None, typer.Option(
        "--mujoco", help="Record the log from this MuJoCo robot (go2, hummingbird).")] = None,
    like: Annotated[str | None, typer.Option(
        help="With --csv: built-in robot or profile file giving limits and radius.")] = None,
    duration: Annotated[float, typer.Option(help="With --mujoco: seconds of commands to record.")] = 300.0,
    out: Annotated[Path | None, typer.Option(help="Profile file to write (default NAME.yaml).")] = None,
    log_out: Annotated[Path | None, typer.Option(help="With --mujoco: also write the log as CSV.")] = None,
    trials: Annotated[int, typer.Option(help="Tracking-protocol trials of the identified plant.")] = 256,
    source_trials: Annotated[int, typer.Option(
        help="Tracking-protocol trials of the MuJoCo source robot.")] = 8,
    seed: Annotated[int, typer.Option(help="Seed of the recorded commands and the protocol.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Fit the reduced-order plant (latency, time constants, acceleration limits, gains,
    noise) to a log; report the per-axis velocity error before/after and the tracking error
    of the identified plant next to the source robot's."""
    if (csv is None) == (mujoco is None):
        raise ConfigError("give exactly one of --csv FILE or --mujoco ROBOT")
    check_seed(seed)
    # the embodiments import torch: loaded when the command runs, not with the CLI
    from cenav.embodiments.mujoco_plant import mujoco_plant_type
    from cenav.embodiments.plant import AXIS_NAMES
    from cenav.embodiments.profiles import builtin_profiles
    from cenav.embodiments.ranges import ROBOT_NAME_PATTERN
    from cenav.embodiments.sysid_runner import SysidRequest, run_sysid

    if not re.fullmatch(ROBOT_NAME_PATTERN, name):  # the profile must load again (`--robot FILE`, `robots add`)
        raise ConfigError(f"--name {name[:60]!r}: a robot name is 1-64 characters of a-z, 0-9, '_' or '-'")
    if name in builtin_profiles():
        raise ConfigError(f"--name '{name}' is a built-in robot; choose another name")
    if log_out is not None and mujoco is None:
        raise ConfigError("--log-out goes with --mujoco (a --csv log is already a file)")
    for flag, target in (("--out", out), ("--log-out", log_out)):
        _check_output(flag, target)
    if trials < 1 or source_trials < 1:
        raise ConfigError("--trials and --source-trials must be >= 1")
    if mujoco is not None:
        mujoco_plant_type(mujoco)  # ConfigError naming the known MuJoCo robots
    elif like is None:
        raise ConfigError("--csv needs --like ROBOT (the robot's limits and radius)")
    request = SysidRequest(
        name=name, mujoco=mujoco, csv=None if csv is None else str(csv), like=like, duration=duration,
        trials=trials, source_trials=source_trials, seed=seed,
        profile_out=str(out if out is not None else Path(f"{name}.yaml")),
        log_out=None if log_out is None else str(log_out),
    )
    with tempfile.TemporaryDirectory() as tmp:  # a recorded log without --log-out is not kept
        result = run_sysid(request, Path(tmp))
    report = result.to_json()
    identified, source_error, path, origin = (result.tracking_error_m, result.source_tracking_error_m,
                                              result.profile_path, result.origin)
    if json_out:
        emit_json(report)
        return
    table = Table(title=f"sysid '{name}' from {origin}",
                  caption="RMS velocity error [m/s, m/s, rad/s]: ideal tracker vs identified model")
    for col in ("axis", "before", "after"):
        table.add_column(col, justify="right")
    for axis in AXIS_NAMES:
        r = report["velocity_rms"][axis]
        table.add_row(axis, f"{r['before']:.3f}", f"{r['after']:.3f}")
    console = table_console()
    console.print(table)
    src = "—" if source_error is None else f"{source_error:.3f} m"
    console.print(f"tracking error: identified {identified:.3f} m, source {src}")
    console.print(f"profile written to {path}")


def register(app: typer.Typer) -> None:
    """Add `sysid` to `app`."""
    app.command("sysid")(sysid_cmd)
