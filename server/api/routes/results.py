"""/api/results: the paper's tables filled with this system's measured numbers."""

from __future__ import annotations

from fastapi import APIRouter

from server.api.deps import StoreDep
from server.experiments import ROWS, fill_table
from server.schemas import ResultsTable, TableName

router = APIRouter(prefix="/api/results", tags=["results"])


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
