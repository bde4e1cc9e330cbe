"""Results files from finished jobs: the export source of an evaluation, its record, and the
experiment hook that writes its children's records into `spec.results_dir`.

The record format and its builder are the library's (`cenav.results.record`,
`cenav.results.export`, torch-free); this module only gathers what the service holds: the
job rows, their `report.json`, and fallbacks for jobs that ran before workers recorded
provenance (the git commit MLflow holds, the registered expert's file).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from cenav.errors import ConfigError
from cenav.results.export import build_record, record_filename
from cenav.results.provenance import file_sha256
from cenav.results.record import ResultRecord
from server.db.models import Job
from server.db.store import Store
from server.schemas import plain_general_expert

__all__ = ["ExportRefused", "export_experiment", "export_source", "job_record"]

_log = logging.getLogger("server.results_export")

# the parts of a report.json a record needs (an evaluation's report also holds every episode)
_EVAL_KEYS = ("suite", "suite_checksum", "levels", "metrics")
_ADAPT_KEYS = ("history", "iterations", "ett_s", "time_to_90_s")


class ExportRefused(Exception):
    """A job that cannot be exported; `status` is the HTTP status the API answers with."""

    def __init__(self, status: int, msg: str) -> None:
        super().__init__(msg)
        self.status = status
        self.msg = msg


def _job_dict(job: Job) -> dict[str, Any]:
    return {"id": job.id, "kind": job.kind, "state": job.state, "spec": dict(job.spec or {}),
            "metrics": dict(job.metrics or {}), "ett_h": None if job.ett_s is None else job.ett_s / 3600.0,
            "result": job.result, "parent_id": job.parent_id, "inputs": dict(job.inputs or {})}


def _report(jobs_dir: Path, job_id: str, keys: tuple[str, ...]) -> dict[str, Any]:
    path = jobs_dir / job_id / "out" / "report.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ExportRefused(409, f"job {job_id} has no readable report.json ({exc})") from exc
    return {k: data[k] for k in keys if k in data}


def _evaluation_of(store: Store, adapt: Job) -> Job:
    """The newest succeeded evaluation of an adapt job's policy (the paper suite first) on the
    fast engine (an `engine: "mujoco"` evaluation is a sim-to-sim check, not a table cell)."""
    jobs, _ = store.list_jobs(kind="evaluate", state="succeeded", robot=adapt.robot, limit=500)
    mine = [j for j in jobs if (j.inputs or {}).get("policy_from_job") == adapt.id
            and j.spec.get("engine", "fast") == "fast"]
    if not mine:
        raise ExportRefused(409, f"adapt job {adapt.id} has no succeeded evaluation; submit one with "
                                 f"`cenav-cli submit eval --robot {adapt.robot} --policy {adapt.id}` and export that")
    paper = [j for j in mine if j.spec.get("suite") == "paper" and not j.spec.get("world")
             and j.spec.get("pairs_per_level") is None]
    return (paper or mine)[0]


def _mlflow_commit(tracking_uri: str | None, run_id: str | None) -> str | None:
    if not tracking_uri or not run_id:
        return None
    import httpx

    try:
        resp = httpx.get(f"{tracking_uri.rstrip('/')}/api/2.0/mlflow/runs/get", params={"run_id": run_id},
                         timeout=5.0)
        resp.raise_for_status()
        params = resp.json()["run"]["data"].get("params", [])
    except (httpx.HTTPError, KeyError, ValueError):
        return None
    return next((p["value"] for p in params if p.get("key") == "git_commit"), None)


def _expert_fallback(store: Store, job: Job) -> dict[str, Any] | None:
    """The registered expert a job used (for jobs without recorded provenance)."""
    inputs = job.inputs or {}
    expert = None
    if "expert_id" in inputs:
        expert = store.get_expert(inputs["expert_id"])
    elif "expert_from_job" in inputs:
        expert = store.expert_of_job(inputs["expert_from_job"])
    if expert is None or not Path(expert.path).is_file():
        return None
    return {"name": f"{expert.kind}:{expert.id}", "sha256": file_sha256(Path(expert.path)), "path": expert.path}


def export_source(store: Store, jobs_dir: Path, job_id: str, tracking_uri: str | None = None) -> dict[str, Any]:
    """The export source of job `job_id` (an evaluate job, or an adapt job: its newest
    succeeded evaluation), as `cenav.results.export.build_record` takes it.

    Raises ExportRefused (404 no such job; 409 not finished, no evaluation, no report;
    422 a job kind that holds no results)."""
    job = store.get_job(job_id)
    if job is None:
        raise ExportRefused(404, f"no job '{job_id}'")
    if job.kind not in ("evaluate", "adapt"):
        article = "an" if job.kind[0] in "aeiou" else "a"
        raise ExportRefused(422, f"job {job_id} is {article} {job.kind} job; export an evaluate or adapt job")
    if job.state != "succeeded":
        raise ExportRefused(409, f"job {job_id} is {job.state}; only a succeeded job can be exported")
    ev = _evaluation_of(store, job) if job.kind == "adapt" else job
    src = store.get_job((ev.inputs or {}).get("policy_from_job", ""))
    adapt = src if src is not None and src.kind == "adapt" else None
    if adapt is not None and adapt.state != "succeeded":
        raise ExportRefused(409, f"evaluation {ev.id} ran the last checkpoint of adapt job {adapt.id}, which "
                                 f"ended {adapt.state}: an unfinished run is not a results cell")
    train = adapt or ev
    source: dict[str, Any] = {
        "evaluate": _job_dict(ev), "evaluate_report": _report(jobs_dir, ev.id, _EVAL_KEYS),
        "adapt": None if adapt is None else _job_dict(adapt),
        "adapt_report": None if adapt is None else _report(jobs_dir, adapt.id, _ADAPT_KEYS),
    }
    if src is not None and src.kind == "pretrain" and src.spec.get("baseline"):  # a Table 2 baseline
        source["policy_baseline"] = src.spec["baseline"]
    elif src is not None and src.kind == "pretrain" and plain_general_expert(src.spec):
        source["policy_expert_kind"] = src.spec.get("expert")  # GE-only of a pretrain job's General Expert
    # (an expert trained on relabelled states or from other weights is not "ge-<kind>": its
    # export names its method)
    if not ((train.result or {}).get("provenance") or {}).get("git_commit"):
        source["git_commit"] = _mlflow_commit(tracking_uri, train.mlflow_run_id) or "unknown"
    if not ((train.result or {}).get("provenance") or {}).get("expert"):
        source["expert"] = _expert_fallback(store, train)
    return source


def job_record(store: Store, jobs_dir: Path, job_id: str, method: str | None = None,
               tracking_uri: str | None = None) -> ResultRecord:
    """The results record of job `job_id` (see `export_source`); a method the job cannot
    have is refused with 422."""
    source = export_source(store, jobs_dir, job_id, tracking_uri)
    try:
        return build_record(source, method=method)
    except ConfigError as exc:
        raise ExportRefused(422, str(exc)) from exc


def resolve_results_dir(results_dir: str, root: Path | None = None) -> Path:
    """`spec.results_dir` of an experiment: a relative path without "..", below `root`
    (the service's working directory: the checkout `cenav-cli up` runs in)."""
    rel = Path(results_dir)
    if rel.is_absolute() or ".." in rel.parts:
        raise ConfigError(f"results_dir must be a relative path without '..', got {results_dir!r}")
    return (root or Path.cwd()) / rel


def export_experiment(store: Store, jobs_dir: Path, experiment: Job, layout: list[dict[str, Any]],
                      method_of_row: dict[str, str], tracking_uri: str | None = None,
                      root: Path | None = None) -> dict[str, Any]:
    """Write the record of every succeeded evaluation of an experiment's `layout` into its
    `spec.results_dir` as `<table>/<method>-<robot>-seed<seed>-<job>.json`.

    `method_of_row` maps a row label to its method id. Returns {"results_dir", "files",
    "errors"}; a child that cannot be exported is listed in "errors", never raised."""
    folder = resolve_results_dir(str(experiment.spec["results_dir"]), root) / str(experiment.spec["table"])
    files: list[str] = []
    errors: list[str] = []
    for entry in layout:
        ev_id = entry.get("eval_job")
        ev = store.get_job(ev_id or "")
        if ev is None or ev.state != "succeeded":
            continue
        try:
            rec = job_record(store, jobs_dir, ev.id, method_of_row.get(entry["method"]), tracking_uri)
            files.append(str(rec.save(folder / record_filename(rec))))
        except (ExportRefused, ConfigError, OSError) as exc:
            errors.append(f"{entry['method']} ({ev.id}): {exc}")
            _log.warning("experiment %s: row %s not exported: %s", experiment.id, entry["method"], exc)
    return {"results_dir": str(folder), "files": files, "errors": errors}
