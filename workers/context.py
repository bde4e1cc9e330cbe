"""What a worker needs to know about the service: where job state, MLflow and files live."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["WorkerContext"]


@dataclass(frozen=True)
class WorkerContext:
    """Connection settings handed to every Ray worker (plain strings: it crosses processes)."""

    database_url: str  # the service's SQL database (SQLite WAL file or PostgreSQL)
    tracking_uri: str  # MLflow tracking server, over HTTP
    experiment: str  # MLflow experiment name (one per study)
    jobs_dir: str  # shared folder holding <job id>/job.log and <job id>/out/

    def job_dir(self, job_id: str) -> Path:
        """The job's folder (log file and outputs)."""
        return Path(self.jobs_dir) / job_id
