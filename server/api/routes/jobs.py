"""/api/jobs: submit, list, show, cancel, retry, logs, events (SSE), metrics, artifacts."""

from __future__ import annotations

import asyncio
import dataclasses
import json
from pathlib import Path
from typing import Annotated, Literal

import anyio
from fastapi import APIRouter, Body, Header, HTTPException, Query, Request, Response
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse
from pydantic import BaseModel, ValidationError
from sqlalchemy.exc import IntegrityError

from server.api.deps import DispatcherDep, PlannerDep, SettingsDep, StoreDep, TokenDep
from server.api.public import job_public
from server.db.models import FINAL_STATES, Job
from server.db.store import RETRY_LOCK, Store, retry_draft
from server.dispatcher import Dispatcher, checkpoint_path, note_in_job_log
from server.planning import Planner, RefusedError
from server.schemas import (
    ArtifactList,
    HistoryEntry,
    JobCreate,
    JobHistory,
    JobList,
    JobPublic,
    LogLines,
    MetricHistory,
)
from server.settings import Settings

router = APIRouter(prefix="/api/jobs", tags=["jobs"])

_SSE_POLL_S = 0.5
_SSE_HEARTBEAT_S = 15.0
State = Literal["queued", "running", "succeeded", "failed", "cancelled"]
Kind = Literal["pretrain", "adapt", "evaluate", "experiment", "sysid"]


def _get(store: StoreDep, job_id: str) -> Job:
    job = store.get_job(job_id)
    if job is None:
        raise HTTPException(status_code=404, detail=f"no job '{job_id}'")
    return job


def _json(model: BaseModel, status_code: int = 200) -> Response:
    """`model` as a JSON response, serialised once (in the worker thread, not the event loop)."""
    return Response(content=model.model_dump_json(), status_code=status_code, media_type="application/json")


def _refused(exc: RefusedError) -> JSONResponse:
    loc = ["body", "spec", *exc.loc] if exc.loc != ("kind",) else ["body", "kind"]
    return JSONResponse(status_code=422, content={"detail": [{"loc": loc, "msg": exc.msg, "type": "value_error"}]})


@router.post("", status_code=201, response_model=JobPublic, dependencies=[TokenDep],
             responses={200: {"model": JobPublic, "description": "repeated Idempotency-Key, same request"},
                        401: {"description": "missing or wrong token"}})
async def submit_job(
    request: Request,
    create: Annotated[JobCreate, Body()],
    store: StoreDep,
    settings: SettingsDep,
    planner: PlannerDep,
    dispatcher: DispatcherDep,
    idempotency_key: Annotated[str | None, Header(max_length=255)] = None,
) -> Response | JobPublic:
    """Submit a job; chains a pretrain or expands an experiment into child jobs."""

    def repeated(existing: Job) -> Response:
        """The job of an earlier submission with this key: 200 when the request is the same,
        422 on the header when it is another (a reused key must not drop a submission)."""
        same = existing.kind == create.kind and existing.spec == json.loads(create.spec.model_dump_json())
        if same:
            return _json(job_public(existing, settings), 200)
        return JSONResponse(status_code=422, content={"detail": [{
            "loc": ["header", "idempotency-key"], "type": "value_error",
            "msg": f"Idempotency-Key {idempotency_key!r} was used for job {existing.id} with another "
                   f"request ({existing.kind} {json.dumps(existing.spec, sort_keys=True)}); use a new key"}]})

    def work() -> Response:
        if idempotency_key:
            existing = store.find_idempotent(idempotency_key)
            if existing is not None:
                return repeated(existing)
        try:
            plan = planner.plan(create.kind, create.spec, create.submitted_by, idempotency_key)
        except RefusedError as exc:
            return _refused(exc)
        try:
            rows = store.create_jobs(plan.drafts)
        except IntegrityError:
            existing = store.find_idempotent(idempotency_key or "")
            if existing is None:
                raise
            return repeated(existing)
        if dispatcher is not None:
            dispatcher.wake()
        return _json(job_public(rows[-1], settings), 201)

    return await anyio.to_thread.run_sync(work, limiter=request.app.state.write_limiter)


@router.get("", response_model=JobList)
async def list_jobs(
    request: Request,
    store: StoreDep,
    settings: SettingsDep,
    kind: Kind | None = None,
    robot: Annotated[str | None, Query(max_length=64)] = None,
    state: State | None = None,
    parent_id: Annotated[str | None, Query(max_length=32)] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> Response:
    """Jobs, newest first, filtered by kind / robot / state / parent, paginated."""

    def work() -> Response:
        items, total = store.list_jobs(kind=kind, robot=robot, state=state, limit=limit, offset=offset,
                                       parent_id=parent_id)
        return _json(JobList(items=[job_public(j, settings, brief=True) for j in items], total=total))

    return await anyio.to_thread.run_sync(work, limiter=request.app.state.read_limiter)


@router.get("/{job_id}", response_model=JobPublic, responses={404: {"description": "no such job"}})
def show_job(job_id: str, store: StoreDep, settings: SettingsDep) -> JobPublic:
    """One job."""
    return job_public(_get(store, job_id), settings)


@router.post("/{job_id}/cancel", response_model=JobPublic, dependencies=[TokenDep],
             responses={404: {"description": "no such job"}, 401: {"description": "missing or wrong token"}})
def cancel_job(job_id: str, store: StoreDep, settings: SettingsDep, dispatcher: DispatcherDep) -> JobPublic:
    """Ask a job to stop: a queued job is cancelled at once, a running one within seconds."""
    _get(store, job_id)
    flagged: dict[str, str] = {}
    job = store.request_cancel(job_id, flagged)
    for jid, state in flagged.items():  # the log says when and why, also for a job no worker ran
        why = "cancel requested" if jid == job_id else f"cancel requested through {job_id}"
        what = "cancelled before start: no worker had started it" if state == "cancelled" else \
            "it stops at its next check"
        note_in_job_log(settings.jobs_dir, jid, f"{why}; {what}", level="INFO", source="server.api")
    if dispatcher is not None:
        dispatcher.wake()
    return job_public(job, settings)  # type: ignore[arg-type]


@router.post("/{job_id}/retry", response_model=JobPublic, status_code=201, dependencies=[TokenDep],
             responses={404: {"description": "no such job"}, 409: {"description": "job not failed/cancelled"},
                        401: {"description": "missing or wrong token"}})
def retry_job(
    job_id: str, store: StoreDep, settings: SettingsDep, dispatcher: DispatcherDep, planner: PlannerDep,
    fresh: Annotated[bool, Query(description="an adapt starts over instead of continuing from the "
                                             "checkpoint the job left")] = False,
) -> JobPublic | JSONResponse:
    """A new job with the same kind, spec and inputs as a failed or cancelled one (where a
    dependency is replaced by its retry, the inputs and the spec's `policy` that named it
    name the replacement: `server.db.store.retry_draft`). An adapt
    that left `last.pt` is continued from it (iteration, optimiser, λ schedule, training
    time), unless `fresh`. An experiment is planned again from its spec: new child jobs,
    except the cells its `results_dir` holds by now and the cells whose evaluation
    succeeded or has a retry that is queued, running or succeeded, whose jobs it takes as
    they are (a cancel of the new experiment reaches those still running), and the cells
    whose training did so while the evaluation failed, which get only a new evaluation. A
    job whose earlier retry is still queued or running is not retried again (409 naming
    that retry). A dependency that failed or was cancelled is replaced by its newest retry,
    or retried along with the job when that retry failed too (or there is none). (The
    retry of a training that an experiment's evaluation waited on is followed by the
    dispatcher, which retries that evaluation: `Dispatcher._retry_evaluations`.)"""
    with RETRY_LOCK:
        job = _get(store, job_id)
        if job.state not in ("failed", "cancelled"):
            raise HTTPException(status_code=409, detail=f"job '{job_id}' is {job.state}; only failed or "
                                                        "cancelled jobs can be retried")
        live = store.live_retry(job.id)
        if live is not None:
            raise HTTPException(status_code=409, detail=f"job '{job_id}' is already being retried as "
                                                        f"'{live.id}' ({live.state}); wait for it or cancel it first")
        return _retry(job, store, settings, dispatcher, planner, fresh)


def _retry(job: Job, store: Store, settings: Settings, dispatcher: Dispatcher | None, planner: Planner,
           fresh: bool) -> JobPublic | JSONResponse:
    """Insert the retry of failed or cancelled `job` (see `retry_job`)."""
    from server.experiments import reusable_cells
    from server.schemas import ExperimentSpec

    job_id = job.id
    if job.kind == "experiment":  # its children ended with it: plan them anew
        try:
            spec = ExperimentSpec.model_validate(job.spec)
        except ValidationError as exc:  # a spec of an older release that is refused now
            raise HTTPException(status_code=409, detail=f"experiment '{job_id}' cannot be planned again: "
                                                        f"{exc.errors()[0]['msg']}; submit a new one") from exc
        try:
            plan = planner.plan("experiment", spec, job.submitted_by, None,
                                reuse=reusable_cells(store, (job.inputs or {}).get("layout", [])))
        except RefusedError as exc:
            return _refused(exc)
        plan.drafts[-1] = dataclasses.replace(plan.main, retry_of=job.id)
        rows = store.create_jobs(plan.drafts)
        if dispatcher is not None:
            dispatcher.wake()
        return job_public(rows[-1], settings)
    deps = [d for d in job.depends_on or []]
    dep_rows = {d.id: d for d in store.get_jobs(deps)}
    if missing := [d for d in deps if d not in dep_rows]:
        raise HTTPException(status_code=409, detail=f"dependency {missing[0]} of '{job_id}' no longer exists; "
                                                    "submit the job again")
    swap: dict[str, str] = {}
    for dep in [dep_rows[d] for d in deps if dep_rows[d].state in ("failed", "cancelled")]:
        # the job waits on the dependency's newest retry, or on a retry made now: the same
        # work done again (a cancel that reached a chained pretrain cancelled both)
        newest = store.live_retry(dep.id) or store.newest_retry(dep.id)
        if newest is None or newest.state in ("failed", "cancelled"):
            again = _retry(newest or dep, store, settings, dispatcher, planner, fresh=False)
            if isinstance(again, JSONResponse):
                return again
            replacement = again.id
        else:
            replacement = newest.id
        swap[dep.id] = replacement
    inputs = dict(job.inputs or {})
    if job.kind == "adapt":
        if fresh:
            inputs.pop("resume_from_job", None)
        elif checkpoint_path(settings.jobs_dir, job.id).is_file():
            inputs["resume_from_job"] = job.id  # else the one this job continued, if any
    (row,) = store.create_jobs([retry_draft(job, swap, inputs)])
    if dispatcher is not None:
        dispatcher.wake()
    return job_public(row, settings)


def _log_path(settings: SettingsDep, job_id: str) -> Path:
    return settings.jobs_dir / job_id / "job.log"


def _tail(path: Path, n: int) -> list[str]:
    if not path.exists():
        return []
    with path.open("rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        block = min(size, max(4096, 200 * n))
        fh.seek(size - block)
        data = fh.read().decode("utf-8", errors="replace")
    lines = data.splitlines()
    if block < size:
        lines = lines[1:]
    return lines[-n:]


@router.get("/{job_id}/logs", response_model=LogLines, responses={404: {"description": "no such job"}})
def job_logs(job_id: str, store: StoreDep, settings: SettingsDep,
             tail: Annotated[int, Query(ge=1, le=100_000)] = 200) -> LogLines:
    """The last `tail` lines of the job's log file."""
    _get(store, job_id)
    return LogLines(lines=_tail(_log_path(settings, job_id), tail))


def _sse(event: str, data: object) -> str:
    return f"event: {event}\ndata: {json.dumps(data, default=str)}\n\n"


@router.get("/{job_id}/history", response_model=JobHistory, responses={404: {"description": "no such job"}})
def job_history(job_id: str, store: StoreDep) -> JobHistory:
    """The job's state changes, oldest first, with suspensions, requeues, resumes and cancel
    requests (the job page's state history)."""
    _get(store, job_id)
    items = []
    for e in store.state_history(job_id):
        d = e.data or {}
        if e.type == "resumed":
            state, detail = "resumed", (f"at iteration {d['iteration']}" if "iteration" in d else None)
        else:
            state = str(d.get("state", "?"))
            detail = d.get("reason") or d.get("error") or ("cancel requested" if d.get("cancel_requested") else None)
        items.append(HistoryEntry(state=state, at=e.created_at, detail=detail))
    return JobHistory(items=items)


@router.get("/{job_id}/events", responses={200: {"content": {"text/event-stream": {}}},
                                            404: {"description": "no such job"}})
async def job_events(job_id: str, request: Request, store: StoreDep, settings: SettingsDep) -> StreamingResponse:
    """SSE: `event: job` on every change, `event: log` per new log line; ends when final."""
    job = await anyio.to_thread.run_sync(store.get_job, job_id)
    if job is None:
        raise HTTPException(status_code=404, detail=f"no job '{job_id}'")
    log_path = _log_path(settings, job_id)

    async def stream():  # type: ignore[no-untyped-def]
        # the cursor first, then the job: a change committed between the two is in the job
        # read here or after the cursor (reading the job first lost a change made in between,
        # and the stream waited for a final state it had already missed)
        cursor = await anyio.to_thread.run_sync(store.last_event_id)
        current = await anyio.to_thread.run_sync(store.get_job, job_id) or job
        offset = 0
        yield _sse("job", job_public(current, settings).model_dump(mode="json"))
        last_beat = asyncio.get_running_loop().time()
        while True:
            if log_path.exists():
                with log_path.open("rb") as fh:
                    fh.seek(offset)
                    chunk = fh.read()
                end = chunk.rfind(b"\n") + 1
                for line in chunk[:end].decode("utf-8", errors="replace").splitlines():
                    yield _sse("log", {"line": line})
                offset += end
            if current.state in FINAL_STATES:
                return
            events = await anyio.to_thread.run_sync(store.events_after, cursor, job_id)
            if events:
                cursor = events[-1].id
                current = await anyio.to_thread.run_sync(store.get_job, job_id) or current
                yield _sse("job", job_public(current, settings).model_dump(mode="json"))
                continue
            now = asyncio.get_running_loop().time()
            if now - last_beat > _SSE_HEARTBEAT_S:
                last_beat = now
                yield ": keepalive\n\n"
            if await request.is_disconnected() or request.app.state.stopping.is_set():
                return  # the client left, or the server is stopping (`server.app.begin_stop`)
            await asyncio.sleep(_SSE_POLL_S)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


@router.get("/{job_id}/metrics", response_model=MetricHistory,
            responses={404: {"description": "no such job"}, 503: {"description": "MLflow unreachable"}})
def job_metrics(job_id: str, store: StoreDep, settings: SettingsDep) -> MetricHistory:
    """Step-indexed metric histories of the job's MLflow run."""
    from server.mlflow_client import MlflowUnavailableError, metric_history

    job = _get(store, job_id)
    if not job.mlflow_run_id:
        return MetricHistory(metrics={})
    try:
        return MetricHistory(metrics=metric_history(settings.tracking_uri, job.mlflow_run_id))  # type: ignore[arg-type]
    except MlflowUnavailableError as exc:
        raise HTTPException(status_code=503, detail=str(exc)) from exc


def _job_files(settings: SettingsDep, job_id: str) -> Path:
    return settings.jobs_dir / job_id


@router.get("/{job_id}/artifacts", response_model=ArtifactList, responses={404: {"description": "no such job"}})
def job_artifacts(job_id: str, store: StoreDep, settings: SettingsDep) -> ArtifactList:
    """Files the job left (log, outputs, checkpoints), relative to its folder."""
    _get(store, job_id)
    root = _job_files(settings, job_id)
    found = []
    for p in sorted(root.rglob("*")) if root.exists() else []:
        try:  # a running job renames its checkpoints into place (last.pt.tmp -> last.pt)
            if p.is_file():
                found.append({"path": str(p.relative_to(root)), "size": p.stat().st_size})
        except FileNotFoundError:
            continue
    return ArtifactList(artifacts=found)  # type: ignore[arg-type]


@router.get("/{job_id}/artifacts/{path:path}", response_class=FileResponse,
            responses={404: {"description": "no such job or file"}})
def download_artifact(job_id: str, path: str, store: StoreDep, settings: SettingsDep) -> FileResponse:
    """Download one file of the job."""
    _get(store, job_id)
    shown = path if len(path) <= 80 else path[:80] + "..."
    missing = HTTPException(status_code=404, detail=f"no file '{shown}' in job '{job_id}'")
    if not _artifact_name_ok(path):
        raise missing
    root = _job_files(settings, job_id).resolve()
    try:
        target = (root / path).resolve()
        found = target.is_relative_to(root) and target.is_file()
    except (OSError, ValueError) as exc:  # ENAMETOOLONG, ELOOP, EACCES, embedded NUL, ...
        raise missing from exc
    if not found:
        raise missing
    return FileResponse(target)


_MAX_ARTIFACT_PATH = 1024  # [characters] below the jobs folder; names of <= 255 bytes (NAME_MAX)


def _artifact_name_ok(path: str) -> bool:
    """Whether `path` can name a file the job wrote: relative, no NUL, each part <= 255
    bytes, <= 1024 characters (longer names cannot exist on disk)."""
    if not path or len(path) > _MAX_ARTIFACT_PATH or "\x00" in path or path.startswith("/"):
        return False
    return all(len(part.encode("utf-8", "surrogateescape")) <= 255 for part in path.split("/"))
