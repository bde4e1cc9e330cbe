"""Database rows → API models (JobPublic ...), with URLs from the settings."""

from __future__ import annotations

import datetime as dt
import json
from typing import Any

from server.db.models import Job
from server.schemas import JobPublic
from server.settings import Settings

__all__ = ["BRIEF_VALUE_BYTES", "brief_spec", "job_public", "mlflow_public_url"]

BRIEF_VALUE_BYTES = 4096  # [bytes] a spec value longer than this is left out of lists and /api/events


def _aware(t: dt.datetime | None) -> dt.datetime | None:
    if t is not None and t.tzinfo is None:
        return t.replace(tzinfo=dt.UTC)
    return t


def mlflow_public_url(settings: Settings) -> str:
    """MLflow UI address as a browser on this machine reaches it."""
    if settings.mlflow_uri:
        return settings.mlflow_uri.rstrip("/")
    return f"http://{settings.public_host or settings.host}:{settings.mlflow_port}"


def brief_spec(spec: dict[str, Any]) -> dict[str, Any]:
    """`spec` with each top-level value longer than `BRIEF_VALUE_BYTES` (an uploaded world,
    a recorded CSV) replaced by `{"elided_bytes": n}`: n is a string's UTF-8 size (a CSV of
    20 MB is not JSON-encoded to be measured), another value's JSON size."""
    out: dict[str, Any] = {}
    for key, value in spec.items():
        if isinstance(value, str):
            size = len(value.encode())
        elif isinstance(value, dict | list):
            size = len(json.dumps(value, default=str))
        else:  # numbers, booleans and None are short
            size = 0
        out[key] = {"elided_bytes": size} if size > BRIEF_VALUE_BYTES else value
    return out


def job_public(job: Job, settings: Settings, brief: bool = False) -> JobPublic:
    """The API view of a job row; `ett_h = ett_s / 3600`. `brief` (job lists, `/api/events`):
    the spec's long values are left out (`brief_spec`), so that a job with a megabyte world
    is not sent whole in every page of the list and again with each of its progress events;
    the job itself (`GET /api/jobs/{id}`) and its own event stream keep them."""
    url = None
    if job.mlflow_run_id and job.mlflow_experiment_id:
        url = f"{mlflow_public_url(settings)}/#/experiments/{job.mlflow_experiment_id}/runs/{job.mlflow_run_id}"
    return JobPublic(
        id=job.id, kind=job.kind, state=job.state, spec=brief_spec(job.spec or {}) if brief else job.spec or {},
        progress=job.progress or 0.0,  # type: ignore[arg-type]
        message=job.message or "", error=job.error, submitted_by=job.submitted_by,
        created_at=_aware(job.created_at), started_at=_aware(job.started_at),  # type: ignore[arg-type]
        finished_at=_aware(job.finished_at), mlflow_run_id=job.mlflow_run_id, mlflow_url=url,
        parent_id=job.parent_id, depends_on=list(job.depends_on or []),
        artifacts=list(job.artifacts or []), metrics=dict(job.metrics or {}),
        ett_h=(job.ett_s / 3600.0) if job.ett_s is not None else None,
        result=job.result, retry_of=job.retry_of,
    )
