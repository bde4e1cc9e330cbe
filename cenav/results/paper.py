"""The paper's three result tables: their rows, columns and published numbers.

Source: /work/shared/ce-nav-paper.tex (the CE-Nav paper):
- `ablation` = Table `tab:ablation_results` ("Ablation study results across four levels of
  obstacle density"), Go2: SR and SPL at N_o = 100, 300, 500, 700, and ETT [h];
- `main` = Table `tab:main_results` ("Comparisons with other methods on Unitree Go2"):
  mSR, mSPL, ETT [h];
- `cross` = Table `tab:cross_embodiment` ("Cross-Embodiment generalization"): mSR, mSPL of
  CE-Nav on each robot.
"N/A" in the paper is None here. mSR / mSPL of an ablation row are not printed in the
paper; `paper_value(..., "msr")` derives them as the mean over the four levels (CE-Nav:
(1.00 + 0.84 + 0.83 + 0.76) / 4 = 0.8575, which is its Table 2 mSR).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

__all__ = ["COLUMNS", "LEVELS", "PAPER", "ROWS", "TABLE_LABELS", "PaperRow", "paper_value", "row"]

LEVELS: Final[tuple[int, ...]] = (100, 300, 500, 700)  # obstacle counts N_o of the levels, paper §4

TABLE_LABELS: Final = MappingProxyType({
    "ablation": "tab:ablation_results", "main": "tab:main_results", "cross": "tab:cross_embodiment"})

COLUMNS: Final = MappingProxyType({
    "ablation": (*tuple(f"{m}_no{n}" for n in LEVELS for m in ("sr", "spl")), "ett_h"),
    "main": ("msr", "mspl", "ett_h"),
    "cross": ("msr", "mspl"),
})


@dataclass(frozen=True)
class PaperRow:
    """One row of a paper table.

    Attributes:
        table: "ablation" | "main" | "cross" (see TABLE_LABELS for the paper's label).
        label: the row as the paper names it ("CE-Nav", "DWA", "Spot", ...).
        method: the method id of the records that fill it (`cenav.results.record.METHODS`).
        robot: the robot it was measured on.
        values: the paper's numbers by column (None: "N/A").
    """

    table: str
    label: str
    method: str
    robot: str
    values: MappingProxyType[str, float | None]


def _row(table: str, label: str, method: str, robot: str, *values: float | None) -> PaperRow:
    return PaperRow(table, label, method, robot, MappingProxyType(dict(zip(COLUMNS[table], values, strict=True))))


ROWS: Final = MappingProxyType({
    # Table tab:ablation_results (Go2)
    "ablation": (
        _row("ablation", "CE-Nav", "cenav", "go2", 1.00, 0.9796, 0.84, 0.8001, 0.83, 0.7796, 0.76, 0.7167, 6),
        _row("ablation", "CE-Nav pure-rl", "pure-rl", "go2", 0.99, 0.9452, 0.64, 0.6006, 0.56, 0.5106, 0.57, 0.5179, 52),
        _row("ablation", "CE-Nav regr-rl", "regr-rl", "go2", 0.46, 0.4215, 0.38, 0.3628, 0.28, 0.2666, 0.35, 0.3320, 7),
        _row("ablation", "CE-Nav dp-rl", "dp-rl", "go2", 1.00, 0.9622, 0.79, 0.7499, 0.77, 0.7231, 0.71, 0.6664, 52),
        _row("ablation", "GE-Only velflow", "ge-velflow", "go2", 0.40, 0.3675, 0.01, 0.0093, 0.0, 0.0, 0.0, 0.0, None),
        _row("ablation", "GE-Only regr", "ge-regression", "go2", 0.10, 0.0909, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, None),
        _row("ablation", "CE-Nav lambda=0.5", "lambda-0.5", "go2",
             1.00, 0.9772, 0.77, 0.7409, 0.73, 0.7019, 0.72, 0.6871, 6),
    ),
    # Table tab:main_results (Go2)
    "main": (
        _row("main", "DWA", "dwa", "go2", 0.6400, 0.6022, None),
        _row("main", "BC", "bc", "go2", 0.0275, 0.0253, None),
        _row("main", "DP", "dp", "go2", 0.0725, 0.0644, None),
        _row("main", "NavRL", "navrl", "go2", 0.6925, 0.6460, 50),
        _row("main", "Ours", "cenav", "go2", 0.8575, 0.8190, 6),
    ),
    # Table tab:cross_embodiment (CE-Nav on each robot)
    "cross": (
        _row("cross", "Unitree Go2", "cenav", "go2", 0.8575, 0.8190),
        _row("cross", "Spot", "cenav", "spot", 0.8325, 0.7123),
        _row("cross", "MagicDog", "cenav", "magicdog", 0.8600, 0.8231),
        _row("cross", "Unitree H1", "cenav", "h1", 0.7450, 0.7223),
        _row("cross", "Hummingbird", "cenav", "hummingbird", 0.8025, 0.7491),
    ),
})

# {table: {row label: {column: paper value}}}, the form `server.experiments` fills tables with
PAPER: Final = MappingProxyType({t: MappingProxyType({r.label: r.values for r in rows}) for t, rows in ROWS.items()})


def row(table: str, method: str, robot: str = "go2") -> PaperRow:
    """The row of `table` filled by `method` on `robot`; KeyError when the table has none."""
    for r in ROWS[table]:
        if r.method == method and r.robot == robot:
            return r
    raise KeyError(f"table {table!r} has no row for {method!r} on {robot!r}")


def paper_value(r: PaperRow, column: str) -> float | None:
    """The paper's value of `column` in row `r`; "msr"/"mspl" of an ablation row are the
    mean of its four levels (the paper prints them only in Tables 2 and 3)."""
    if column in r.values:
        return r.values[column]
    if column in ("msr", "mspl") and r.table == "ablation":
        per = [r.values[f"{column[1:]}_no{n}"] for n in LEVELS]
        return None if any(v is None for v in per) else sum(per) / len(per)  # type: ignore[arg-type,misc]
    raise KeyError(f"table {r.table!r} has no column {column!r}")
