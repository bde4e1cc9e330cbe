"""The paper's three tables built from a folder of results files: mean ± std over seeds.

A row of table T (`cenav.results.paper.ROWS[T]`) is filled by every record of its method on
its robot, evaluated on the `paper` suite. Each cell is the mean over those records, the
sample standard deviation (n - 1 in the denominator; none for n < 2), n, and the paper's
value beside it. A row without records says "not measured". Records of one cell must agree
on the suite (checksum) and the training budget; mixing them is refused, naming the files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cenav import vocabulary
from cenav.errors import ConfigError
from cenav.results.paper import COLUMNS, ROWS, TABLE_LABELS, PaperRow, paper_value
from cenav.results.record import ResultRecord

__all__ = ["NOT_MEASURED", "Cell", "Stat", "Table", "TableRow", "build_table", "cell_markdown",
           "check_comparable", "column_value", "select", "stat", "table_json", "table_markdown"]

NOT_MEASURED = "not measured"
_HEADERS = {"msr": "mSR", "mspl": "mSPL", "ett_h": "ETT [h]"}


@dataclass(frozen=True)
class Stat:
    """Mean, sample standard deviation (None for n < 2) and count of some values."""

    mean: float
    std: float | None
    n: int


def stat(values: Sequence[float]) -> Stat | None:
    """`Stat` of `values` (None when empty); std = sqrt(Σ (x - mean)² / (n - 1))."""
    if not values:
        return None
    n = len(values)
    mean = math.fsum(values) / n
    std = math.sqrt(math.fsum((x - mean) ** 2 for x in values) / (n - 1)) if n > 1 else None
    return Stat(mean, std, n)


@dataclass(frozen=True)
class Cell:
    """One table cell: measured `stat` (None: not measured), the paper's value, the jobs."""

    column: str
    stat: Stat | None
    paper: float | None
    jobs: tuple[str, ...]
    applicable: bool = True  # False: ETT of a method without training (DWA, GE-only, BC, DP)


@dataclass(frozen=True)
class TableRow:
    """One row: the paper's row, its cells by column and the files that filled it."""

    paper: PaperRow
    cells: dict[str, Cell]
    files: tuple[str, ...]

    @property
    def n(self) -> int:
        """Records behind the row."""
        return len(self.files)


@dataclass(frozen=True)
class Table:
    """A built table; `budgets` and `suites` describe the records it holds."""

    name: str
    columns: tuple[str, ...]
    rows: tuple[TableRow, ...]
    suites: tuple[str, ...]
    budgets: tuple[str, ...]
    machines: tuple[str, ...] = ()


def select(records: Sequence[tuple[Path, ResultRecord]], method: str, robot: str,
           suite: str = "paper") -> list[tuple[Path, ResultRecord]]:
    """The records of `method` on `robot` evaluated on suite `suite` (by suite name)."""
    return [(p, r) for p, r in records if r.method == method and r.config.robot == robot and r.suite.name == suite]


def _budget(r: ResultRecord) -> str:
    if r.config.variant is None:
        return "none"
    if r.config.minutes is not None:
        return f"{r.config.minutes:g} min"
    return f"{r.config.iterations} iterations"


def _expert_sha(r: ResultRecord) -> str:
    return r.expert.sha256 if r.expert is not None else "none"


def check_comparable(chosen: Sequence[tuple[Path, ResultRecord]], what: str, same_expert: bool = True) -> None:
    """Refuse records of one cell that differ in suite checksum, training budget, episodes
    per level or (with `same_expert`) stage-1 expert sha256: a re-shipped General Expert
    starts new cells and never joins old ones. Records of two methods compared with each
    other pass False. A record of a partial evaluation (`pairs_per_level`) is refused
    outright: averaged with whole-suite runs it passed for another seed."""
    for p, r in chosen:  # a file made by hand or by an older export: not a cell
        partial = (r.spec.get("evaluate") or {}).get("pairs_per_level")
        if partial is not None:
            raise ConfigError(f"{what}: {p} evaluated only {partial} pair(s) per level (pairs_per_level); "
                              "a cell holds evaluations of the whole suite: move it out of the folder")
    keys = [(lambda r: r.suite.checksum, "suite checksum"), (_budget, "training budget"),
            (lambda r: "/".join(str(lv.episodes) for lv in r.levels), "episodes per level")]
    if same_expert:
        keys.append((_expert_sha, "expert checksum"))
    for key, name in keys:
        values = {key(r): p for p, r in chosen}
        if len(values) > 1:
            shown = "; ".join(f"{v} ({p})" for v, p in values.items())
            raise ConfigError(f"{what}: the records differ in {name}: {shown}; keep one per cell")


def column_value(r: ResultRecord, column: str) -> float | None:
    """The value a record gives a column (`sr_no300`, `msr`, `ett_h`, ...); None if absent."""
    if column == "msr":
        return r.msr
    if column == "mspl":
        return r.mspl
    if column == "ett_h":
        return r.ett_h
    kind, _, level = column.partition("_no")
    lv = r.level(int(level))
    return None if lv is None else getattr(lv, kind)


def build_table(name: str, records: Sequence[tuple[Path, ResultRecord]], suite: str = "paper") -> Table:
    """Table `name` ("ablation" | "main" | "cross") from `records` (see the module docstring)."""
    if name not in ROWS:
        raise ConfigError(f"--table must be one of {' | '.join(ROWS)}, got {name!r}")
    columns = COLUMNS[name]
    rows = []
    used: list[ResultRecord] = []
    for prow in ROWS[name]:
        chosen = select(records, prow.method, prow.robot, suite)
        check_comparable(chosen, f"table {name}, row {prow.label!r}")
        used += [r for _, r in chosen]
        cells = {}
        for col in columns:
            pairs = [(r.job_id, v) for _, r in chosen if (v := column_value(r, col)) is not None]
            applicable = col != "ett_h" or prow.method in vocabulary.VARIANTS
            cells[col] = Cell(col, stat([v for _, v in pairs]), paper_value(prow, col), tuple(j for j, _ in pairs),
                              applicable)
        rows.append(TableRow(prow, cells, tuple(str(p) for p, _ in chosen)))
    suites = tuple(sorted({f"{r.suite.name} v{r.suite.version} ({r.suite.checksum[:12]})" for r in used}))
    budgets = tuple(sorted({_budget(r) for r in used if r.config.variant is not None}))
    machines = tuple(sorted({m.describe() for r in used if (m := r.machine) is not None}))
    return Table(name, columns, tuple(rows), suites, budgets, machines)


def _header(col: str) -> str:
    if col in _HEADERS:
        return _HEADERS[col]
    kind, _, level = col.partition("_no")
    return f"{kind.upper()} {level}"


def _fmt(value: float, col: str) -> str:
    return f"{value:.2f}" if col == "ett_h" else f"{value:.3f}"


def _paper_fmt(value: float | None, col: str) -> str:
    """A paper value as the paper prints it: SR 2 decimals, SPL / mSR / mSPL 4, ETT whole hours."""
    if value is None:
        return "N/A"
    if col == "ett_h":
        return f"{value:g}"
    return f"{value:.2f}" if col.startswith("sr_") else f"{value:.4f}"


def cell_markdown(cell: Cell) -> str:
    """"0.850 ± 0.020 [0.8575]", "0.850 [0.8575]" (n = 1), "not measured [0.8575]"; the
    paper's value in brackets, "[N/A]" where the paper has none; "N/A" alone for ETT of a
    method without training."""
    paper = _paper_fmt(cell.paper, cell.column)
    if not cell.applicable:
        return "N/A"
    if cell.stat is None:
        return f"{NOT_MEASURED} [{paper}]"
    s = cell.stat
    text = _fmt(s.mean, cell.column) + ("" if s.std is None else f" ± {_fmt(s.std, cell.column)}")
    return f"{text} [{paper}]"


def table_markdown(table: Table) -> str:
    """The table as GitHub markdown: a caption line, the grid, and what it was built from."""
    cols = table.columns
    lines = [f"Table `{TABLE_LABELS[table.name]}`: mean ± std over seeds (n files per row), "
             "the paper's value in brackets.", "",
             "| method | robot | n | " + " | ".join(_header(c) for c in cols) + " |",
             "|---|---|---|" + "---|" * len(cols)]
    for r in table.rows:
        lines.append(f"| {r.paper.label} | {r.paper.robot} | {r.n} | "
                     + " | ".join(cell_markdown(r.cells[c]) for c in cols) + " |")
    lines += ["", f"Suite: {', '.join(table.suites) or 'none'}. "
                  f"Training budget per run: {', '.join(table.budgets) or 'none'}. "
                  f"Machine: {'; '.join(table.machines) or 'not recorded'}."]
    return "\n".join(lines) + "\n"


def table_json(table: Table) -> dict[str, Any]:
    """The table as a JSON object: rows with their cells (mean, std, n, paper, jobs)."""
    return {
        "table": table.name, "label": TABLE_LABELS[table.name], "columns": list(table.columns),
        "suites": list(table.suites), "budgets": list(table.budgets), "machines": list(table.machines),
        "rows": [{
            "method": r.paper.label, "method_id": r.paper.method, "robot": r.paper.robot, "n": r.n,
            "files": list(r.files),
            "cells": {c: {"mean": None if cell.stat is None else cell.stat.mean,
                          "std": None if cell.stat is None else cell.stat.std,
                          "n": 0 if cell.stat is None else cell.stat.n,
                          "paper": cell.paper, "jobs": list(cell.jobs), "applicable": cell.applicable}
                      for c, cell in r.cells.items()},
        } for r in table.rows],
    }
