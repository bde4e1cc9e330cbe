"""`cenav-cli sysid`: identify a fast plant (a robot profile) from a command/odometry log.

The log comes from a MuJoCo robot (`--mujoco go2`, recorded here for `--duration` s) or a
CSV a user brings (`--csv FILE`, columns timestamp, cmd_vx, cmd_vy, cmd_vyaw, x, y, yaw; the
limits and radius then come from `--like`). The fit is cenav/embodiments/sysid.py; the
profile is written to `--out` (load it with `--robot FILE`, register it with `robots add`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
import yaml
from rich.console import Console
from rich.table import Table

from cenav.cli.output import emit_json
from cenav.embodiments.plant import AXIS_NAMES
from cenav.embodiments.profiles import builtin_profiles, get_profile, profile_to_dict
from cenav.embodiments.robot import ControllerParams
from cenav.embodiments.sysid import (
    CommandLog,
    axis_report,
    identify,
    read_log_csv,
    record_mujoco_log,
    write_log_csv,
)
from cenav.embodiments.tracking import tracking_error
from cenav.errors import ConfigError

__all__ = ["register"]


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
    if name in builtin_profiles():
        raise ConfigError(f"--name '{name}' is a built-in robot; choose another name")
    if trials < 1 or source_trials < 1:
        raise ConfigError("--trials and --source-trials must be >= 1")
    base = ControllerParams()
    source_error: float | None = None
    if mujoco is not None:
        from cenav.embodiments.mujoco_plant import make_mujoco_plant

        source = make_mujoco_plant(mujoco, source_trials, seed=seed)  # RobotUnavailable names the install
        limits, radius = source.limits, source.radius
        if mujoco in builtin_profiles():
            base = get_profile(mujoco).controller
        log: CommandLog = record_mujoco_log(mujoco, duration=duration, seed=seed)
        if log_out is not None:
            write_log_csv(log, log_out)
        source_error = tracking_error(source, seed=seed).error_m
        origin = f"MuJoCo {mujoco}, {log.duration:.0f} s of random commands (seed {seed})"
    else:
        assert csv is not None
        if like is None:
            raise ConfigError("--csv needs --like ROBOT (the robot's limits and radius)")
        template = get_profile(like)
        limits, radius, base = template.limits, template.radius, template.controller
        log = read_log_csv(csv)
        origin = f"CSV {csv.name}, {log.duration:.0f} s"
    result = identify(log, name, limits, radius, base=base,
                      source=f"identified by cenav sysid from {origin}")
    identified = tracking_error(result.profile, num_trials=trials, seed=seed).error_m
    path = out if out is not None else Path(f"{name}.yaml")
    path.write_text(yaml.safe_dump(profile_to_dict(result.profile), sort_keys=False))
    report: dict[str, Any] = {
        "name": name,
        "profile": str(path),
        "log": origin,
        "steps": result.steps,
        "velocity_rms": axis_report(result),
        "tracking_error_m": {"identified": round(identified, 4),
                             "source": None if source_error is None else round(source_error, 4)},
        "controller": profile_to_dict(result.profile)["controller"],
    }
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
    console = Console()
    console.print(table)
    src = "—" if source_error is None else f"{source_error:.3f} m"
    console.print(f"tracking error: identified {identified:.3f} m, source {src}")
    console.print(f"profile written to {path}")


def register(app: typer.Typer) -> None:
    """Add `sysid` to `app`."""
    app.command("sysid")(sysid_cmd)
