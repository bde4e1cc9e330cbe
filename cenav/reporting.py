"""Reporter: how a long-running method call tells the outside world how it is doing.

The method (`cenav/`) never imports the service. Long entry points (dataset generation,
training, evaluation) take a `Reporter`; the service's workers pass one that writes to the
database and MLflow, the CLI passes one that draws a progress bar.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Protocol, runtime_checkable

__all__ = ["Cancelled", "LoggingReporter", "NullReporter", "Reporter"]

_log = logging.getLogger("cenav")


class Cancelled(Exception):
    """Raised inside an entry point when `Reporter.should_stop()` turned true.

    Entry points check `should_stop()` at safe points (after a checkpoint, between
    iterations) and raise this so the caller can mark the job cancelled, keeping the logs,
    metrics and last checkpoint already written.
    """


@runtime_checkable
class Reporter(Protocol):
    """Sink for progress, metrics and artifacts of one entry-point call."""

    def progress(self, fraction: float, message: str = "") -> None:
        """Overall completion in [0, 1] with a short human-readable status."""

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        """One scalar metric; `step` is the iteration / sample count it belongs to."""

    def params(self, values: dict[str, object]) -> None:
        """Run parameters (robot, variant, seed, config hash ...), logged once."""

    def artifact(self, path: Path, kind: str = "file") -> None:
        """A file that should be kept with the run (checkpoint, rollouts, plot)."""

    def should_stop(self) -> bool:
        """True once a cancellation was requested; entry points then raise `Cancelled`."""


class NullReporter:
    """Reporter that only forwards messages to the `cenav` logger."""

    def progress(self, fraction: float, message: str = "") -> None:
        _log.debug("progress %.3f %s", fraction, message)

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        _log.debug("metric %s=%s step=%s", name, value, step)

    def params(self, values: dict[str, object]) -> None:
        _log.debug("params %s", values)

    def artifact(self, path: Path, kind: str = "file") -> None:
        _log.debug("artifact %s (%s)", path, kind)

    def should_stop(self) -> bool:
        return False


class LoggingReporter(NullReporter):
    """Reporter that logs progress at INFO level (used by scripts and examples)."""

    def progress(self, fraction: float, message: str = "") -> None:
        _log.info("[%5.1f%%] %s", 100.0 * fraction, message)
