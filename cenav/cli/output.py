"""Shared helpers for CLI output: `--json` printing and rich tables."""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING, Any

import typer

from cenav.json_safe import map_non_finite

if TYPE_CHECKING:
    from rich.console import Console

__all__ = ["PIPED_WIDTH", "emit_json", "finite", "table_console"]

PIPED_WIDTH = 200  # [columns] of a table printed to a pipe or a file


def table_console() -> Console:
    """The Rich console for tables on stdout: the terminal's width, or `PIPED_WIDTH`
    columns when stdout is a pipe or a file and $COLUMNS is unset. Rich assumes 80 columns
    there and cut cells to "1.…" (`cenav-cli robots | less` lost the yaw limit and the
    tracking error), where no one can widen the window."""
    from rich.console import Console

    console = Console()
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console = Console(width=PIPED_WIDTH)
    return console


def finite(value: Any) -> Any:
    """`value` with every NaN or ±inf number (Python or numpy) replaced by None, recursively
    through dicts, lists and tuples: an undefined metric (SR of a level without episodes)
    becomes JSON `null`, never the non-JSON `NaN`."""
    return map_non_finite(value, lambda _x: None)


def emit_json(payload: Any) -> None:
    """Print `payload` as indented, strictly valid JSON on stdout (the `--json` form of every
    command); undefined numbers are printed as null (see `finite`)."""
    typer.echo(json.dumps(finite(payload), indent=2, sort_keys=True, default=str, allow_nan=False))
