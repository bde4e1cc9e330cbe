"""A `Reporter` that draws a rich progress bar on stderr (shared by long CLI commands)."""

from __future__ import annotations

import logging
from pathlib import Path
from types import TracebackType

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

__all__ = ["ProgressReporter"]

_log = logging.getLogger("cenav.cli")


class ProgressReporter:
    """Reporter drawing one progress bar; metrics shown in the bar's status text.

    Use as a context manager: `with ProgressReporter("pretrain") as rep: pretrain(..., rep)`.
    `quiet=True` (e.g. with --json) draws nothing. Ctrl-C is not caught here: the entry
    point's own checkpointing makes a rerun resume.
    """

    def __init__(self, title: str, quiet: bool = False) -> None:
        self.title = title
        self.quiet = quiet
        self.metrics: dict[str, float] = {}
        self.artifacts: list[Path] = []
        self._progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.percentage:>5.1f}%"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            TextColumn("{task.fields[status]}"),
            console=Console(stderr=True),
            disable=quiet,
        )
        self._task = self._progress.add_task(title, total=1.0, status="")

    def __enter__(self) -> ProgressReporter:
        self._progress.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._progress.stop()

    def progress(self, fraction: float, message: str = "") -> None:
        self._progress.update(self._task, completed=min(max(fraction, 0.0), 1.0), status=message)

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        self.metrics[name] = float(value)
        _log.debug("metric %s=%s step=%s", name, value, step)

    def params(self, values: dict[str, object]) -> None:
        _log.debug("params %s", values)

    def artifact(self, path: Path, kind: str = "file") -> None:
        self.artifacts.append(Path(path))

    def should_stop(self) -> bool:
        return False
