"""The paper's tables as experiments: which child jobs fill which row, and the filled table.

`ablation` = Table `tab:ablation_results`, `main` = Table `tab:main_results`,
`cross` = Table `tab:cross_embodiment`. Paper numbers are kept beside the measured ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from cenav.results.paper import PAPER as _PAPER
from cenav.results.paper import ROWS as _PAPER_ROWS
from server.schemas import AdaptSpec, EvaluateSpec, ExperimentSpec

if TYPE_CHECKING:
    from pathlib import Path

    from server.db.models import Job
    from server.db.store import Store

__all__ = ["COLUMNS", "METHOD_OF_ROW", "PAPER", "ROWS", "ChildRow", "expand_experiment", "export_results",
           "fill_table"]

_LEVELS = (100, 300, 500, 700)  # obstacle counts N_o of the evaluation levels, paper §4
COLUMNS: dict[str, list[str]] = {
    "ablation": [f"{m}_no{n}" for n in _LEVELS for m in ("sr", "spl")] + ["ett_h"],
    "main": ["msr", "mspl", "ett_h"],
    "cross": ["msr", "mspl"],
}

# row label -> (how the row is produced), per table.
#   ("adapt", variant): an adapt job then an evaluate of its policy
#   ("eval", policy):   an evaluate of a non-learned (dwa) or stage-1 policy
ROWS: dict[str, list[tuple[str, tuple[str, str]]]] = {
    "ablation": [
        ("CE-Nav", ("adapt", "cenav")),
        ("CE-Nav pure-rl", ("adapt", "pure-rl")),
        ("CE-Nav regr-rl", ("adapt", "regr-rl")),
        ("CE-Nav dp-rl", ("adapt", "dp-rl")),
        ("GE-Only velflow", ("eval", "velflow")),
        ("GE-Only regr", ("eval", "regression")),
        ("CE-Nav lambda=0.5", ("adapt", "lambda-0.5")),
    ],
    "main": [
        ("DWA", ("eval", "dwa")),
        ("BC", ("eval", "bc")),
        ("DP", ("eval", "dp")),
        ("NavRL", ("adapt", "navrl")),
        ("Ours", ("adapt", "cenav")),
    ],
    "cross": [
        ("Unitree Go2", ("robot", "go2")),
        ("Spot", ("robot", "spot")),
        ("MagicDog", ("robot", "magicdog")),
        ("Unitree H1", ("robot", "h1")),
        ("Hummingbird", ("robot", "hummingbird")),
    ],
}


# Paper numbers, Tables tab:ablation_results, tab:main_results, tab:cross_embodiment: one
# source, `cenav.results.paper` (the results files' tables use the same)
PAPER: dict[str, dict[str, dict[str, float | None]]] = {
    t: {label: dict(values) for label, values in rows.items()} for t, rows in _PAPER.items()
}
# row label -> method id of the records that fill it (`cenav.results.record.METHODS`), per table
METHOD_OF_ROW: dict[str, dict[str, str]] = {t: {r.label: r.method for r in rows} for t, rows in _PAPER_ROWS.items()}


@dataclass(frozen=True)
class ChildRow:
    """The child jobs of one table row, as plain specs (the planner turns them into jobs).

    Attributes:
        method: the row label ("CE-Nav", "DWA", ...).
        adapt: the adapt job whose policy the row evaluates (None: a non-learned or stage-1
            policy, named by `evaluate.policy`); it gives the `ett_h` column.
        evaluate: the evaluation giving the SR/SPL columns; with `adapt` its policy is that
            adapt job's (the planner fills in the job id).
    """

    method: str
    adapt: AdaptSpec | None
    evaluate: EvaluateSpec


def expand_experiment(spec: ExperimentSpec) -> list[ChildRow]:
    """The rows of table `spec.table` as child specs; evaluations run on the paper suite."""
    rows: list[ChildRow] = []
    for method, (how, arg) in ROWS[spec.table]:
        robot = arg if how == "robot" else spec.robot
        if how in ("adapt", "robot"):
            variant = "cenav" if how == "robot" else arg
            adapt = AdaptSpec(robot=robot, variant=variant, minutes=spec.minutes)  # type: ignore[arg-type]
            rows.append(ChildRow(method, adapt, EvaluateSpec(robot=robot, policy="dwa", suite="paper")))
        else:
            rows.append(ChildRow(method, None, EvaluateSpec(robot=robot, policy=arg, suite="paper")))
    return rows


def fill_table(table: str, layout: list[dict[str, Any]], jobs: dict[str, Job]) -> dict[str, Any]:
    """The table `{table, columns, rows: [{method, cells: {col: {value, paper, job_id, state}}}]}`.

    A cell's value is None until its job succeeded; `state` is that job's state (None: no
    job), so a failed cell differs from a pending one; `ett_h = ett_s / 3600` of the adapt job.
    """
    columns = COLUMNS[table]
    rows = []
    for entry in layout:
        method = entry["method"]
        paper = PAPER[table].get(method, {})
        ev = jobs.get(entry.get("eval_job") or "")
        ad = jobs.get(entry.get("adapt_job") or "")
        cells: dict[str, dict[str, Any]] = {}
        for col in columns:
            value: float | None = None
            job_id = None
            src = ad if col == "ett_h" else ev  # the job the cell's value comes from
            if col == "ett_h":
                job_id = ad.id if ad is not None else None
                if ad is not None and ad.state == "succeeded" and ad.ett_s is not None:
                    value = ad.ett_s / 3600.0
            else:
                job_id = ev.id if ev is not None else None
                if ev is not None and ev.state == "succeeded":
                    raw = (ev.metrics or {}).get(col)
                    value = float(raw) if raw is not None else None
            cells[col] = {"value": value, "paper": paper.get(col), "job_id": job_id,
                          "state": src.state if src is not None else None}
        rows.append({"method": method, "cells": cells})
    return {"table": table, "columns": columns, "rows": rows}


def export_results(store: Store, jobs_dir: Path, experiment: Job, tracking_uri: str | None = None) -> dict[str, Any] | None:
    """The export hook: once experiment `experiment` is filled, write a results file per
    succeeded evaluation into `spec.results_dir` (`server.results_export.export_experiment`);
    None when the spec names no folder."""
    if not (experiment.spec or {}).get("results_dir"):
        return None
    from server.results_export import export_experiment

    layout = (experiment.inputs or {}).get("layout", [])
    return export_experiment(store, jobs_dir, experiment, layout, METHOD_OF_ROW[experiment.spec["table"]],
                             tracking_uri)
