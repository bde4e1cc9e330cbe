"""`cenav-cli` commands: robots (list the built-in profiles), tracking-error (measure one)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from cenav.cli.output import emit_json
from cenav.embodiments.profiles import builtin_profiles, get_profile, load_profile
from cenav.embodiments.robot import RobotProfile
from cenav.embodiments.tracking import TrackingResult, tracking_error

__all__ = ["register"]

JsonFlag = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


def _row(profile: RobotProfile, result: TrackingResult) -> dict[str, Any]:
    lim = profile.limits
    return {
        "name": profile.name,
        "limits": {"vx": lim.vx, "vy": lim.vy, "vyaw": lim.vyaw},
        "radius_m": profile.radius,
        "tracking_error_m": round(result.error_m, 4),
        "final_error_m": round(result.final_error_m, 4),
        "paper_tracking_error_m": result.paper_m,
        "relative_to_paper": (
            None if result.relative_error is None else round(result.relative_error, 4)
        ),
        "num_trials": result.num_trials,
        "seed": result.seed,
    }


def _table(rows: list[dict[str, Any]], title: str) -> Table:
    table = Table(
        title=title,
        caption="vx, vy in m/s; vyaw in rad/s; radius and errors in m",
    )
    table.add_column("robot", no_wrap=True)
    for col in ("vx", "vy", "vyaw", "radius", "error", "paper", "vs paper"):
        table.add_column(col, justify="right", no_wrap=True)
    for r in rows:
        paper, rel = r["paper_tracking_error_m"], r["relative_to_paper"]
        table.add_row(
            r["name"],
            f"{r['limits']['vx']:.2f}",
            f"{r['limits']['vy']:.2f}",
            f"{r['limits']['vyaw']:.2f}",
            f"{r['radius_m']:.2f}",
            f"{r['tracking_error_m']:.3f}",
            "—" if paper is None else f"{paper:.2f}",
            "—" if rel is None else f"{100 * rel:+.1f} %",
        )
    return table


def robots(
    json_out: JsonFlag = False,
    trials: Annotated[int, typer.Option(help="Trials of the tracking-error protocol.")] = 256,
    seed: Annotated[int, typer.Option(help="Seed of commands and plant noise.")] = 0,
) -> None:
    """List the built-in robots: limits, radius, measured tracking error vs the paper's."""
    rows = [
        _row(p, tracking_error(p, num_trials=trials, seed=seed))
        for p in builtin_profiles().values()  # five profiles, each batched over trials
    ]
    if json_out:
        emit_json({"robots": rows})
        return
    title = "Built-in robots: tracking error vs Table tab:controller_details"
    Console().print(_table(rows, title))


def tracking_error_cmd(
    robot: Annotated[
        str, typer.Option("--robot", help="Built-in robot name or profile file.")
    ] = "go2",
    profile: Annotated[
        Path | None, typer.Option("--profile", help="YAML/JSON profile file (overrides --robot).")
    ] = None,
    trials: Annotated[int, typer.Option(help="Trials of the protocol.")] = 256,
    seed: Annotated[int, typer.Option(help="Seed of commands and plant noise.")] = 0,
    json_out: JsonFlag = False,
) -> None:
    """Measure one robot's tracking error (protocol in cenav/embodiments/tracking.py)."""
    prof = load_profile(profile) if profile is not None else get_profile(robot)
    row = _row(prof, tracking_error(prof, num_trials=trials, seed=seed))
    if json_out:
        emit_json(row)
        return
    Console().print(_table([row], f"Tracking error of '{prof.name}'"))


def register(app: typer.Typer) -> None:
    """Add this module's commands to `app`."""
    app.command("robots")(robots)
    app.command("tracking-error")(tracking_error_cmd)
