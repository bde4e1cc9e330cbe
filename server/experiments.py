"""The paper's tables as experiments: which child jobs fill which row, and the filled table.

`ablation` = Table `tab:ablation_results`, `main` = Table `tab:main_results`,
`cross` = Table `tab:cross_embodiment`. Paper numbers are kept beside the measured ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from server.schemas import AdaptSpec, EvaluateSpec, ExperimentSpec

if TYPE_CHECKING:
    from server.db.models import Job

__all__ = ["COLUMNS", "PAPER", "ROWS", "ChildRow", "expand_experiment", "fill_table"]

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
        ("BC", ("eval", "regression")),
        ("DP", ("eval", "diffusion")),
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


def _ablation_paper(*values: float | None) -> dict[str, float | None]:
    return dict(zip(COLUMNS["ablation"], values, strict=True))


# Paper numbers, Tables tab:ablation_results, tab:main_results, tab:cross_embodiment
PAPER: dict[str, dict[str, dict[str, float | None]]] = {
    "ablation": {
        "CE-Nav": _ablation_paper(1.00, 0.9796, 0.84, 0.8001, 0.83, 0.7796, 0.76, 0.7167, 6),
        "CE-Nav pure-rl": _ablation_paper(0.99, 0.9452, 0.64, 0.6006, 0.56, 0.5106, 0.57, 0.5179, 52),
        "CE-Nav regr-rl": _ablation_paper(0.46, 0.4215, 0.38, 0.3628, 0.28, 0.2666, 0.35, 0.3320, 7),
        "CE-Nav dp-rl": _ablation_paper(1.00, 0.9622, 0.79, 0.7499, 0.77, 0.7231, 0.71, 0.6664, 52),
        "GE-Only velflow": _ablation_paper(0.40, 0.3675, 0.01, 0.0093, 0.0, 0.0, 0.0, 0.0, None),
        "GE-Only regr": _ablation_paper(0.10, 0.0909, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, None),
        "CE-Nav lambda=0.5": _ablation_paper(1.00, 0.9772, 0.77, 0.7409, 0.73, 0.7019, 0.72, 0.6871, 6),
    },
    "main": {
        "DWA": {"msr": 0.6400, "mspl": 0.6022, "ett_h": None},
        "BC": {"msr": 0.0275, "mspl": 0.0253, "ett_h": None},
        "DP": {"msr": 0.0725, "mspl": 0.0644, "ett_h": None},
        "NavRL": {"msr": 0.6925, "mspl": 0.6460, "ett_h": 50},
        "Ours": {"msr": 0.8575, "mspl": 0.8190, "ett_h": 6},
    },
    "cross": {
        "Unitree Go2": {"msr": 0.8575, "mspl": 0.8190},
        "Spot": {"msr": 0.8325, "mspl": 0.7123},
        "MagicDog": {"msr": 0.8600, "mspl": 0.8231},
        "Unitree H1": {"msr": 0.7450, "mspl": 0.7223},
        "Hummingbird": {"msr": 0.8025, "mspl": 0.7491},
    },
}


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
