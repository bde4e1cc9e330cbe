"""`cenav-cli`: the command-line entry point.

Each command group lives in its own module and registers itself on the app:
`bench`, `evaluate` (eval), `robots` (robots, tracking-error), `expert` (pretrain, expert
...), `adapt` (adapt), `service` (up, submit, jobs, ...), `results` (results, results export), `sysid` (sysid). Errors caused by user input
(`cenav.errors.CENavError`) print one line and exit with status 2, never a traceback.
"""

from __future__ import annotations

import logging
import sys

import typer

from cenav.cli import adapt, bench, evaluate, expert, results, robots, service, suites, sysid
from cenav.errors import CENavError

__all__ = ["app", "main"]

_app = typer.Typer(
    name="cenav-cli",
    help="CE-Nav: cross-embodiment navigation — library commands and the service client.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)

for _module in (bench, evaluate, robots, expert, adapt, service, results, suites, sysid):
    _module.register(_app)


def app() -> None:
    """Console-script entry: run the Typer app, turning user errors into one-line messages."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        _app()
    except CENavError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


main = app
