"""/api/results: the paper's tables filled with this system's measured numbers, and the
results record of one finished evaluation (what `cenav-cli results export` writes)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query

from cenav.results.record import METHODS
from server.api.deps import SettingsDep, StoreDep
from server.experiments import ROWS, fill_table
from server.schemas import ResultsTable, TableName

router = APIRouter(prefix="/api/results", tags=["results"])

Method = Literal[METHODS]  # type: ignore[valid-type]


@router.get("", response_model=ResultsTable)
def results(store: StoreDep, table: TableName = "main") -> ResultsTable:
    """The newest experiment of `table`, filled live from its children; paper values beside."""
    experiments, _ = store.list_jobs(kind="experiment", limit=500)
    latest = next((j for j in experiments if j.spec.get("table") == table), None)
    if latest is None:
        layout = [{"method": m, "adapt_job": None, "eval_job": None} for m, _ in ROWS[table]]
        return ResultsTable(**fill_table(table, layout, {}))
    layout = (latest.inputs or {}).get("layout", [])
    children = {j.id: j for j in store.get_jobs(latest.depends_on or [])}
    return ResultsTable(**fill_table(table, layout, children), experiment_id=latest.id)


@router.get("/records/{job_id}", response_model=dict[str, Any],
            responses={404: {"description": "no such job"},
                       409: {"description": "not succeeded, no evaluation of the adapt job, or no report"},
                       422: {"description": "a job kind without results, or a method it cannot have"}})
def job_record(
    job_id: Annotated[str, Path(max_length=32)], store: StoreDep, settings: SettingsDep,
    method: Annotated[Method | None, Query(description="the table row's method (default: from the job)")] = None,
) -> dict[str, Any]:
    """The results record (`cenav.results.record`, format "cenav-result" v1) of a succeeded
    evaluate job, or of an adapt job through its newest succeeded evaluation."""
    from server.results_export import ExportRefused, job_record

    try:
        return job_record(store, settings.jobs_dir, job_id, method, settings.tracking_uri).to_json()
    except ExportRefused as exc:
        raise HTTPException(status_code=exc.status, detail=exc.msg) from exc


@router.get("/files", response_model=dict[str, Any],
            responses={409: {"description": "the results folder holds a malformed file"}})
def results_files(settings: SettingsDep, table: TableName = "main") -> dict[str, Any]:
    """Table `table` built from the results files in the service's `results_dir` (what
    `cenav-cli results --from results/ --table TABLE --format json` prints), with the folder."""
    from cenav.errors import ConfigError
    from cenav.results.record import load_records
    from cenav.results.tables import build_table, table_json

    folder = settings.results_dir
    try:
        records = load_records(folder) if folder.is_dir() else []
        built = table_json(build_table(table, records))
    except ConfigError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from exc
    return {"results_dir": str(folder), **built}
