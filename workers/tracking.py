"""MLflow over HTTP for one job: a run with params, buffered step metrics and artifacts."""

from __future__ import annotations

import hashlib
import json
import logging
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["RunLogger", "config_hash", "git_commit"]

_log = logging.getLogger("workers.tracking")


def config_hash(spec: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of a job spec (first 12 hex digits)."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:12]


def git_commit() -> str:
    """Commit of the code the worker runs, or "unknown" outside a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=5, check=True)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class RunLogger:
    """One MLflow run per job; metrics are buffered and sent in batches (≤ 1 request/s)."""

    def __init__(self, tracking_uri: str, experiment: str, run_name: str, tags: dict[str, str],
                 run_id: str | None = None) -> None:
        """Open a new run, or re-open run `run_id` (a resumed job continues its run)."""
        from mlflow import MlflowClient

        self.client = MlflowClient(tracking_uri=tracking_uri)
        exp = self.client.get_experiment_by_name(experiment)
        if exp is None:
            try:
                exp_id = self.client.create_experiment(experiment)
            except Exception:  # another worker created it first
                found = self.client.get_experiment_by_name(experiment)
                if found is None:
                    raise
                exp_id = found.experiment_id
        else:
            exp_id = exp.experiment_id
        self.experiment_id = str(exp_id)
        if run_id is not None:
            self.client.update_run(run_id, status="RUNNING")
            for key, value in tags.items():
                self.client.set_tag(run_id, key, value)
            self.run_id = run_id
        else:
            run = self.client.create_run(self.experiment_id, run_name=run_name, tags=tags)
            self.run_id = run.info.run_id
        self._pending: list[Any] = []
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()

    def params(self, values: dict[str, object]) -> None:
        """Log run parameters (values stringified, MLflow's limit of 6000 chars each)."""
        from mlflow.entities import Param

        params = [Param(str(k), str(v)[:6000]) for k, v in values.items()]
        for i in range(0, len(params), 100):
            self.client.log_batch(self.run_id, params=params[i : i + 100])

    def metric(self, name: str, value: float, step: int | None) -> None:
        """Queue one step-indexed metric; flushed at most once a second."""
        from mlflow.entities import Metric

        with self._lock:
            self._pending.append(Metric(name, float(value), int(time.time() * 1000), int(step or 0)))
        if time.monotonic() - self._last_flush > 1.0:
            self.flush()

    def flush(self) -> None:
        """Send queued metrics."""
        with self._lock:
            pending, self._pending = self._pending, []
            self._last_flush = time.monotonic()
        for i in range(0, len(pending), 500):
            self.client.log_batch(self.run_id, metrics=pending[i : i + 500])

    def artifact(self, path: Path, artifact_path: str | None = None) -> None:
        """Upload a file or folder to the run's artifact store (HTTP, served by MLflow)."""
        if path.is_dir():
            self.client.log_artifacts(self.run_id, str(path), artifact_path)
        else:
            self.client.log_artifact(self.run_id, str(path), artifact_path)

    def suspend(self) -> None:
        """Flush and mark the run SCHEDULED: the job went back to the queue to resume it."""
        try:
            self.flush()
        finally:
            self.client.update_run(self.run_id, status="SCHEDULED")

    def end(self, status: str) -> None:
        """Flush and close the run (`FINISHED`, `FAILED` or `KILLED`)."""
        try:
            self.flush()
        finally:
            self.client.set_terminated(self.run_id, status=status)
