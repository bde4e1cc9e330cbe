"""Shared helpers for CLI output: `--json` printing and rich tables."""

from __future__ import annotations

import json
import math
from numbers import Integral, Real
from typing import Any

import typer

__all__ = ["emit_json", "finite"]


def finite(value: Any) -> Any:
    """`value` with every NaN or ±inf number (Python or numpy) replaced by None, recursively
    through dicts, lists and tuples: an undefined metric (SR of a level without episodes)
    becomes JSON `null`, never the non-JSON `NaN`."""
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def emit_json(payload: Any) -> None:
    """Print `payload` as indented, strictly valid JSON on stdout (the `--json` form of every
    command); undefined numbers are printed as null (see `finite`)."""
    typer.echo(json.dumps(finite(payload), indent=2, sort_keys=True, default=str, allow_nan=False))
