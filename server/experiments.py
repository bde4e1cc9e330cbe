"""The paper's tables as experiments: which child jobs fill which row, and the filled table.

`ablation` = Table `tab:ablation_results`, `main` = Table `tab:main_results`,
`cross` = Table `tab:cross_embodiment`. Paper numbers are kept beside the measured ones.
An experiment runs each of its rows once per seed; a (row, seed) cell that a results file
of its `results_dir` already holds is taken from that file instead of being run again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeGuard

from cenav.errors import ConfigError
from cenav.results.paper import PAPER as _PAPER
from cenav.results.paper import ROWS as _PAPER_ROWS
from cenav.results.record import SUPERSEDED, ResultRecord, load_records
from cenav.results.tables import check_comparable, column_value, select, stat
from server.results_export import export_experiment, resolve_results_dir
from server.schemas import AdaptSpec, EvaluateSpec, ExperimentSpec

if TYPE_CHECKING:
    from server.db.models import Job
    from server.db.store import Store

__all__ = ["COLUMNS", "METHOD_OF_ROW", "PAPER", "ROWS", "ChildRow", "Covered", "covered_cells", "expand_experiment",
           "export_results", "fill_table", "relink_layout", "reusable_cells", "takeable"]

_LEVELS = (100, 300, 500, 700)  # obstacle counts N_o of the evaluation levels, paper §4
COLUMNS: dict[str, list[str]] = {
    "ablation": [f"{m}_no{n}" for n in _LEVELS for m in ("sr", "spl")] + ["ett_h"],
    "main": ["msr", "mspl", "ett_h"],
    "cross": ["msr", "mspl"],
}

# row label -> (how the row is produced), per table.
#   ("adapt", variant): an adapt job then an evaluate of its policy
#   ("eval", policy):   an evaluate of a non-learned (dwa) or stage-1 policy
#   ("robot", robot):   ("adapt", "cenav") on that robot (Table 3)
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
    """The child jobs of one (table row, seed) cell, as plain specs (the planner turns them
    into jobs).

    Attributes:
        method: the row label ("CE-Nav", "DWA", ...).
        adapt: the adapt job whose policy the row evaluates (None: a non-learned or stage-1
            policy, named by `evaluate.policy`); it gives the `ett_h` column.
        evaluate: the evaluation giving the SR/SPL columns; with `adapt` its policy is that
            adapt job's (the planner fills in the job id).
        seed: the cell's seed: the adapt job's training seed (its evaluation uses the same
            seed for the plants' noise), or, for an evaluation-only row, the plant-noise seed.
    """

    method: str
    adapt: AdaptSpec | None
    evaluate: EvaluateSpec
    seed: int = 0


@dataclass(frozen=True)
class Covered:
    """A (row, seed) cell that a results file already holds (`cenav.results.record`).

    Attributes:
        file: the file, as `<results_dir>/<path>.json` (relative to the service's working
            directory; new files go to `<results_dir>/<table>/`).
        job_id: the evaluate job the record holds; adapt_job_id: its training job (or None).
        values: the record's value of each column of the table (None: not in the record).
    """

    file: str
    job_id: str
    adapt_job_id: str | None
    values: Mapping[str, float | None]

    def to_json(self) -> dict[str, Any]:
        """The layout entry's `covered_by` object."""
        return {"file": self.file, "job_id": self.job_id, "adapt_job_id": self.adapt_job_id,
                "values": dict(self.values)}


def _selected(spec: ExperimentSpec) -> list[tuple[str, tuple[str, str]]]:
    """The rows of `spec.table` that `spec.rows` names (all without it), in table order."""
    return [(label, how) for label, how in ROWS[spec.table] if spec.rows is None or label in spec.rows]


def expand_experiment(spec: ExperimentSpec) -> list[ChildRow]:
    """The (row, seed) cells of table `spec.table` as child specs, row by row and, within a
    row, seed by seed (`spec.seeds`); only the rows `spec.rows` names, when it names some.

    An adapt row gives, per seed, an adapt job with that training seed (`spec.minutes`,
    `spec.num_envs`) and an evaluation of its policy with the same seed. An evaluation-only
    row (DWA, GE-only, BC, DP) gives one evaluation per seed, the seed of the plants' noise.
    Evaluations run on the paper suite."""
    rows: list[ChildRow] = []
    for method, (how, arg) in _selected(spec):
        robot = arg if how == "robot" else spec.robot
        for seed in spec.seeds:
            evaluate = EvaluateSpec(robot=robot, policy="dwa" if how != "eval" else arg, suite="paper", seed=seed)
            adapt = None
            if how in ("adapt", "robot"):
                variant = "cenav" if how == "robot" else arg
                adapt = AdaptSpec(robot=robot, variant=variant, minutes=spec.minutes, seed=seed,  # type: ignore[arg-type]
                                  num_envs=spec.num_envs)
            rows.append(ChildRow(method, adapt, evaluate, seed))
    return rows


def relink_layout(layout: list[dict[str, Any]], ids: Mapping[str, str]) -> list[dict[str, Any]]:
    """`layout` with each entry's `adapt_job` / `eval_job` renamed by `ids` (old id: new id),
    as when an experiment takes a child's retry for the child."""
    return [{**e, **{k: ids[e[k]] for k in ("adapt_job", "eval_job") if e.get(k) in ids}} for e in layout]


def takeable(job: Job | None) -> TypeGuard[Job]:
    """Whether an experiment may wait on `job` instead of running it again: it exists, did
    not fail and was not cancelled, and no cancel was asked for (a job still running out
    its cancel grace is as good as cancelled)."""
    return job is not None and job.state not in ("failed", "cancelled") and job.cancel_requested_at is None


def reusable_cells(store: Store, layout: list[dict[str, Any]]) -> dict[tuple[str, int], tuple[str | None, str | None]]:
    """The (row label, seed) cells of an ended experiment's `layout` that a retry of it need
    not run again: {cell: (adapt job id or None, evaluate job id or None)}.

    - A cell whose evaluation succeeded, or failed but has a retry that is queued, running or
      succeeded (`Store.replacements`), gives both jobs: the retry takes them as they are (and
      so never runs a cell twice beside a child's retry).
    - A cell whose evaluation failed with no such retry, while its training succeeded or has
      such a retry, gives that training and None: the retry plans only a new evaluation of
      it (a failed evaluation does not cost a second training).
    - A job whose cancel was asked for (it may still be running out its grace) is not taken.

    A cell a results file covered is not listed: the retry's planner finds the file."""
    entries = [e for e in layout if not e.get("covered_by") and e.get("eval_job")]
    jobs = {j.id: j for j in store.get_jobs([e["eval_job"] for e in entries])}
    ended = [i for i, j in jobs.items() if j.state != "succeeded"]
    newer = store.replacements(ended) if ended else {}
    done: dict[tuple[str, int], tuple[str | None, str | None]] = {}
    lost: list[dict[str, Any]] = []  # evaluation gone for good: is its training still good?
    for entry in entries:
        ev = newer.get(entry["eval_job"]) or jobs.get(entry["eval_job"])
        if not takeable(ev):
            if entry.get("adapt_job"):
                lost.append(entry)
            continue
        adapt = (ev.inputs or {}).get("policy_from_job") if entry.get("adapt_job") else None
        done[(str(entry["method"]), int(entry["seed"]))] = (adapt, ev.id)
    trainings = {j.id: j for j in store.get_jobs([e["adapt_job"] for e in lost])}
    retrained = store.replacements([i for i, j in trainings.items() if j.state != "succeeded"]) if lost else {}
    for entry in lost:
        train = retrained.get(entry["adapt_job"]) or trainings.get(entry["adapt_job"])
        if takeable(train):
            done[(str(entry["method"]), int(entry["seed"]))] = (train.id, None)
    return done


def covered_cells(spec: ExperimentSpec, root: Path | None = None) -> dict[tuple[str, int], Covered]:
    """The (row label, seed) cells of `spec` that a results file below `<results_dir>/`
    already holds: a record (read with `cenav.results.load_records`, so superseded folders
    are skipped) of the row's method and robot, on the paper suite, with that seed. The whole
    folder counts, as `cenav-cli results --from` reads it: Table 3's Go2 row is Table 1's
    CE-Nav cells. {} without `results_dir` or folder. `root` is the service's working
    directory (default: the current one).

    Raises ConfigError when a file there is malformed, when the records of one row differ in
    suite checksum, training budget or expert, when a trained row's record has a budget other
    than `spec.minutes`, or when a record was made with an earlier release of the shipped
    expert the row uses now (`_stale_expert`): either would not be comparable with the runs
    this experiment adds."""
    if spec.results_dir is None:
        return {}
    folder = resolve_results_dir(spec.results_dir, root)
    if not folder.is_dir():
        return {}
    records = load_records(folder)
    shown = Path(spec.results_dir)
    out: dict[tuple[str, int], Covered] = {}
    for label, (how, arg) in _selected(spec):
        robot = arg if how == "robot" else spec.robot
        chosen = [(p, r) for p, r in select(records, METHOD_OF_ROW[spec.table][label], robot)
                  if r.config.seed in spec.seeds]
        check_comparable(chosen, f"results_dir {shown}, row {label!r}")
        for path, rec in chosen:
            stale = _stale_expert(rec, how, arg)
            if stale is not None:
                raise ConfigError(f"{shown / path.relative_to(folder)} {stale}; move it into a folder marked "
                                  f"superseded (one holding {SUPERSEDED}) or out of {shown} (git keeps it), "
                                  "or use another results_dir")
            if how != "eval" and (rec.config.minutes is None or not math.isclose(rec.config.minutes, spec.minutes)):
                budget = "an iterations budget" if rec.config.minutes is None else f"{rec.config.minutes:g} min"
                raise ConfigError(f"{shown / path.relative_to(folder)} was trained with {budget}, this experiment "
                                  f"with {spec.minutes:g} min; use the same minutes or another results_dir")
            if (label, rec.config.seed) not in out:  # the first file by path, as load_records sorts them
                out[(label, rec.config.seed)] = Covered(
                    str(shown / path.relative_to(folder)), rec.job_id, rec.adapt_job_id,
                    {col: column_value(rec, col) for col in COLUMNS[spec.table]})
    return out


def _stale_expert(rec: ResultRecord, how: str, arg: str) -> str | None:
    """Why `rec` was made with another release of the shipped General Expert that its row
    uses today (the adapt variant's `VARIANT_EXPERT` kind, or the GE-only row's kind), or
    None: it names no shipped expert, a trained one, or today's file (same sha256)."""
    from cenav.models.shipped import find_shipped
    from cenav.vocabulary import VARIANT_EXPERT

    kind = arg if how == "eval" else VARIANT_EXPERT.get("cenav" if how == "robot" else arg)
    if rec.expert is None or kind is None or rec.expert.name != f"ge-{kind}":
        return None
    today = find_shipped(f"ge-{kind}")
    if today is None or today.sha256 == rec.expert.sha256:
        return None
    return (f"was made with an earlier release of {rec.expert.name} ({rec.expert.sha256[:10]}…); the shipped one "
            f"is {today.sha256[:10]}…, and a cell never mixes two experts")


_IN_PROGRESS = ("running", "queued")  # the order "least advanced" reads: running before queued


def _cell_state(states: list[str | None]) -> str | None:
    """The state of a cell of several seeds: the least advanced of its jobs' states (running,
    queued, then failed, cancelled, then succeeded); None when no seed has a job."""
    known = [s for s in states if s is not None]
    for state in (*_IN_PROGRESS, "failed", "cancelled", "succeeded"):
        if state in known:
            return state
    return known[0] if known else None


def _seed_part(entry: Mapping[str, Any], col: str, jobs: Mapping[str, Job]) -> tuple[
    float | None, str | None, str | None, str | None
]:
    """(value, job id, state, file) one layout entry (one seed) gives column `col`."""
    cover = entry.get("covered_by")
    if cover:
        job_id = cover.get("adapt_job_id") if col == "ett_h" else cover.get("job_id")
        raw = (cover.get("values") or {}).get(col)
        return (None if raw is None else float(raw)), job_id, "succeeded", cover.get("file")
    job = jobs.get(entry.get("adapt_job" if col == "ett_h" else "eval_job") or "")
    if job is None:
        return None, None, None, None
    value: float | None = None
    if job.state == "succeeded":
        if col == "ett_h":
            value = None if job.ett_s is None else job.ett_s / 3600.0
        else:
            raw = (job.metrics or {}).get(col)
            value = float(raw) if raw is not None else None
    return value, job.id, job.state, None


def fill_table(table: str, layout: list[dict[str, Any]], jobs: Mapping[str, Job]) -> dict[str, Any]:
    """The table `{table, columns, rows: [{method, cells: {col: cell}}]}`, one row per row
    label of `layout` (in its order), over all of that row's entries (one per seed).

    A cell is `{value, paper, job_id, state, n, std, job_ids, files}`: `value` the mean over
    the seeds whose job succeeded or whose results file covers them (None: none yet), `n`
    their number and `std` the sample standard deviation (None for n < 2); `job_id` the
    first seed's job, `job_ids` every seed's; `state` the least advanced state of those jobs
    (a covered seed counts as succeeded; None: no job), so a failed cell differs from a
    pending one; `files` the results files that cover seeds. `ett_h = ett_s / 3600` of the
    adapt job.
    """
    columns = COLUMNS[table]
    groups: dict[str, list[dict[str, Any]]] = {}
    for entry in layout:
        groups.setdefault(entry["method"], []).append(entry)
    rows = []
    for method, entries in groups.items():
        paper = PAPER[table].get(method, {})
        cells: dict[str, dict[str, Any]] = {}
        for col in columns:
            parts = [_seed_part(e, col, jobs) for e in entries]
            s = stat([v for v, _, _, _ in parts if v is not None])
            job_ids = [j for _, j, _, _ in parts if j is not None]
            cells[col] = {"value": None if s is None else s.mean, "paper": paper.get(col),
                          "job_id": job_ids[0] if job_ids else None, "state": _cell_state([st for _, _, st, _ in parts]),
                          "n": 0 if s is None else s.n, "std": None if s is None else s.std,
                          "job_ids": job_ids, "files": [f for _, _, _, f in parts if f is not None]}
        rows.append({"method": method, "cells": cells})
    return {"table": table, "columns": columns, "rows": rows}


def export_results(store: Store, jobs_dir: Path, experiment: Job, tracking_uri: str | None = None) -> dict[str, Any] | None:
    """The export hook: once experiment `experiment` is filled, write a results file per
    succeeded evaluation into `spec.results_dir` (`server.results_export.export_experiment`;
    cells covered by a file already there have no evaluation, so they are not written again);
    None when the spec names no folder."""
    if not (experiment.spec or {}).get("results_dir"):
        return None
    layout = (experiment.inputs or {}).get("layout", [])
    return export_experiment(store, jobs_dir, experiment, layout, METHOD_OF_ROW[experiment.spec["table"]],
                             tracking_uri)
