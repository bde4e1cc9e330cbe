"""`ServiceReporter`: the `cenav.reporting.Reporter` of a job running on a Ray worker.

Progress goes to the database (throttled, ≤ 4 writes/s), metrics to MLflow (step-indexed)
and to the job row (latest value), artifacts to MLflow; `should_stop()` reads the job's
cancel flag (≤ 2 reads/s) so entry points stop within a second of a cancel.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from server.db.store import Store
from workers.tracking import RunLogger

__all__ = ["ServiceReporter"]

_log = logging.getLogger("workers.reporter")
_PROGRESS_PERIOD_S = 0.25
_METRICS_PERIOD_S = 1.0
_CANCEL_POLL_S = 0.5


class ServiceReporter:
    """Reporter that streams one job's progress and metrics to the DB and MLflow."""

    def __init__(self, job_id: str, store: Store, run: RunLogger | None, out_dir: Path) -> None:
        self.job_id = job_id
        self.store = store
        self.run = run
        self.out_dir = out_dir
        self._last_progress = 0.0
        self._pending_progress: tuple[float, str] | None = None
        self._latest: dict[str, float] = {}
        self._last_metrics = 0.0
        self._metrics_dirty = False
        self._last_cancel_poll = 0.0
        self._stop = False

    def progress(self, fraction: float, message: str = "") -> None:
        _log.info("[%5.1f%%] %s", 100.0 * fraction, message)
        self._pending_progress = (fraction, message)
        now = time.monotonic()
        if now - self._last_progress >= _PROGRESS_PERIOD_S or fraction >= 1.0:
            self._flush_progress(now)

    def _flush_progress(self, now: float) -> None:
        if self._pending_progress is not None:
            fraction, message = self._pending_progress
            self.store.set_progress(self.job_id, fraction, message)
            self._pending_progress = None
        self._last_progress = now
        # the metrics reported since the last write go with the progress they led to: an
        # adapt reports an iteration's metrics, then its progress, and the dispatcher reads
        # its time/collect_s and time/update_s to size the cancel grace (server.dispatcher)
        if self._metrics_dirty:
            self._flush_metrics(now)

    def _flush_metrics(self, now: float) -> None:
        self.store.set_metrics(self.job_id, dict(self._latest))
        self._last_metrics = now
        self._metrics_dirty = False

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        self._latest[name] = float(value)
        if self.run is not None:
            self.run.metric(name, value, step)
        self._metrics_dirty = True
        now = time.monotonic()
        if now - self._last_metrics >= _METRICS_PERIOD_S:
            self._flush_metrics(now)

    @property
    def reported(self) -> frozenset[str]:
        """Names of the metrics the entry point reported (already in MLflow with their steps)."""
        return frozenset(self._latest)

    def params(self, values: dict[str, object]) -> None:
        if self.run is not None:
            self.run.params(values)

    def artifact(self, path: Path, kind: str = "file") -> None:
        path = Path(path)
        try:
            rel = str(path.resolve().relative_to(self.out_dir.resolve()))
        except ValueError:
            rel = path.name
        self.store.add_artifact(self.job_id, rel, kind)
        if self.run is not None and path.exists():
            self.run.artifact(path, kind if kind != "file" else None)

    def should_stop(self) -> bool:
        now = time.monotonic()
        if self._pending_progress is not None and now - self._last_progress >= _PROGRESS_PERIOD_S:
            # a message held back by the period is written at the next check, not at the next
            # progress call (an iteration later: the dashboard would show the one before)
            self._flush_progress(now)
        if not self._stop and now - self._last_cancel_poll >= _CANCEL_POLL_S:
            self._last_cancel_poll = now
            self._stop = self.store.cancel_requested(self.job_id)
        return self._stop

    def close(self) -> None:
        """Write what is still buffered (progress, latest metrics, MLflow batch)."""
        self._flush_progress(time.monotonic())
        if self._latest:
            self.store.set_metrics(self.job_id, dict(self._latest))
        if self.run is not None:
            self.run.flush()
