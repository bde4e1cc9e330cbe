"""Shared helpers for CLI output: `--json` printing and rich tables."""

from __future__ import annotations

import json
from typing import Any

import typer

__all__ = ["emit_json"]


def emit_json(payload: Any) -> None:
    """Print `payload` as indented JSON on stdout (the `--json` form of every command)."""
    typer.echo(json.dumps(payload, indent=2, sort_keys=True, default=str))
