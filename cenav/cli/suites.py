"""`cenav-cli suite check|calibrate` and `cenav-cli dwa tune`: is a benchmark passable for a
robot, how its worlds were calibrated, and how DWA was tuned to a robot."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from cenav import vocabulary as vocab
from cenav.cli.output import emit_json, table_console
from cenav.cli.progress import ProgressReporter
from cenav.errors import ConfigError

__all__ = ["register"]

JsonFlag = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


def suite_check(
    robot: Annotated[str, typer.Option(help="robot profile name or profile file")],
    suite: Annotated[str, typer.Option(help=f"suite: {vocab.choices(vocab.SUITES)}, or a suite JSON")] = "paper",
    json_out: JsonFlag = False,
) -> None:
    """Passable fraction of the suite's pairs, per level, at the robot's radius."""
    from cenav.embodiments.profiles import get_profile
    from cenav.eval.calibration import suite_passability
    from cenav.eval.suite import get_suite, radius_warning

    profile = get_profile(robot)
    s = get_suite(suite)
    fractions = suite_passability(s, (profile.radius,))[profile.radius]
    payload = {
        "suite": s.name, "version": s.version, "checksum": s.checksum, "robot": profile.name,
        "radius_m": profile.radius, "selected_for_radius_m": s.pair_radius,
        "levels": [{"num_obstacles": n, "passable": f} for n, f in zip(s.levels, fractions, strict=True)],
        "warning": None,
    }
    payload["warning"] = radius_warning(s, profile.radius)
    if json_out:
        emit_json(payload)
        return
    console = table_console()
    table = Table(title=f"{s.name} v{s.version} for {profile.name} (radius {profile.radius:.2f} m)")
    table.add_column("N_o", justify="right")
    table.add_column("passable", justify="right")
    for n, f in zip(s.levels, fractions, strict=True):
        table.add_row(str(n), f"{f:.2f}")
    console.print(table)
    if payload["warning"]:
        typer.echo(f"warning: {payload['warning']}", err=True)


def suite_calibrate(
    out: Annotated[Path, typer.Option(help="JSON file for the calibration table")],
    pairs: Annotated[int, typer.Option(help="trial pairs per level")] = 25,
    json_out: JsonFlag = False,
) -> None:
    """Re-measure the world calibration (docs/DESIGN.md §3): every candidate distribution's
    passable fractions and DWA's SR per level (ideal agent and tuned Go2)."""
    from cenav.eval.calibration import CANDIDATES, calibrate

    if pairs < 1:
        raise ConfigError(f"--pairs must be >= 1, got {pairs}")
    with ProgressReporter("calibrating worlds", quiet=json_out) as rep:
        result = calibrate(CANDIDATES, pairs_per_level=pairs, reporter=rep)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    if json_out:
        emit_json(result)
        return
    typer.echo(f"wrote {out}")


def _numbers(option: str, raw: str, lo: float, hi: float, none_ok: bool = False) -> tuple[float | None, ...]:
    """Parse a comma-separated list of numbers in [lo, hi] ('none' too with `none_ok`)."""
    out: list[float | None] = []
    for item in (x.strip() for x in raw.split(",")):
        if none_ok and item.lower() == "none":
            out.append(None)
            continue
        try:
            value = float(item)
        except ValueError:
            raise ConfigError(f"{option}: {item!r} is not a number{' or none' if none_ok else ''}") from None
        if not lo <= value <= hi:
            raise ConfigError(f"{option}: {value} is outside [{lo}, {hi}]")
        out.append(value)
    if not out or len(set(out)) != len(out):
        raise ConfigError(f"{option} needs distinct values, got {raw!r}")
    return tuple(out)


def dwa_tune(
    robot: Annotated[str, typer.Option(help="robot profile name or profile file")],
    out: Annotated[Path | None, typer.Option(
        help="JSON file for the search (the project's are results/dwa_tuning/ROBOT.json); none written without it")] = None,
    pairs: Annotated[int, typer.Option(help="tuning pairs per level")] = 25,
    margins: Annotated[str, typer.Option(help="safety margins to search \\[m], comma-separated")] = "0.05,0.1,0.15",
    caps: Annotated[str, typer.Option(
        help="speed caps to search \\[m/s], comma-separated; 'none' = the robot's own limits")] = "none,1.0",
    json_out: JsonFlag = False,
) -> None:
    """Search DWA's safety margin, speed cap, motion model and window for a robot on the
    held-out tuning forests (never the evaluation suite); print every row and the best."""
    from cenav.embodiments.profiles import resolve_profile
    from cenav.eval.suite import generate_suite
    from cenav.expert.dwa_tuning import tune_dwa, tuning_grid, tuning_suite_spec

    if resolve_profile(robot) is None:  # a name or file it cannot read is a ConfigError there
        raise ConfigError("--robot ideal: DWA is tuned to a robot's low-level controller, and the ideal agent "
                          "has none (it executes every command exactly); give a robot")
    if pairs < 1:
        raise ConfigError(f"--pairs must be >= 1, got {pairs}")
    grid = tuning_grid(_numbers("--margins", margins, lo=0.0, hi=1.0),
                       _numbers("--caps", caps, lo=0.05, hi=20.0, none_ok=True))
    suite = generate_suite(tuning_suite_spec(pairs))
    with ProgressReporter(f"tuning DWA for {robot}", quiet=json_out) as rep:
        result = tune_dwa(robot, grid=grid, suite=suite, reporter=rep)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
    if json_out:
        emit_json(result)
        return
    table = Table(title=f"DWA tuning for {result['robot']} ({result['pairs']} pairs, {suite.name})")
    for col in ("tuning", "SR per level", "mSR", "mSPL", "coll.", "t/o"):
        table.add_column(col)
    for row in result["rows"]:  # type: ignore[union-attr]
        table.add_row(
            row["label"], " / ".join(f"{x:.2f}" for x in row["sr"]), f"{row['msr']:.3f}",
            f"{row['mspl']:.3f}", str(row["collisions"]), str(row["timeouts"]),
        )
    table_console().print(table)
    typer.echo(f"best: {result['best']}")


def register(app: typer.Typer) -> None:
    """Add the `suite` and `dwa` command groups."""
    suite_app = typer.Typer(help="Benchmark suites: passability and calibration.", no_args_is_help=True)
    suite_app.command("check")(suite_check)
    suite_app.command("calibrate")(suite_calibrate)
    app.add_typer(suite_app, name="suite")
    dwa_app = typer.Typer(help="DWA tuned to a robot.", no_args_is_help=True)
    dwa_app.command("tune")(dwa_tune)
    app.add_typer(dwa_app, name="dwa")
