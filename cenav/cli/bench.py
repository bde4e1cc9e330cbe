"""`cenav-cli bench ...`: speed benchmarks (sim, expert, train, policy).

Each module adds its own sub-command to `bench_app` (e.g. `cenav/cli/expert.py` adds
`bench expert`), so benchmarks live beside the code they measure.
"""

from __future__ import annotations

import typer

__all__ = ["bench_app", "register"]

bench_app = typer.Typer(help="Speed benchmarks; each prints a figure (use --json).", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    """Add the `bench` group to `app`."""
    app.add_typer(bench_app, name="bench")
