"""The live results table's cells (web/static/js/results.js `cellStatus`) show
"mean ± std (n=k)" over an experiment's seeds, run by Node on the module itself."""

from __future__ import annotations

from pathlib import Path

RESULTS_JS = Path(__file__).resolve().parents[2] / "web" / "static" / "js" / "results.js"


def test_a_cell_of_several_seeds_shows_mean_std_and_n_and_a_pending_one_its_state(node_map) -> None:
    got = node_map(RESULTS_JS, "cellStatus", [[c] for c in [
        {"value": 0.7, "std": 0.2, "n": 3, "state": "succeeded"},
        {"value": 0.81, "std": None, "n": 1, "state": "queued"},  # one seed done, others queued
        {"value": 0.5, "state": "succeeded"},  # a server without n/std: the value alone
        {"value": None, "std": None, "n": 0, "state": "queued"},
        {"value": None, "std": None, "n": 0, "state": "failed"},
    ]])
    assert got == [{"text": "0.7 ± 0.2 (n=3)", "status": "measured"}, {"text": "0.81 (n=1)", "status": "measured"},
                   {"text": "0.5", "status": "measured"}, {"text": "pending", "status": "pending"},
                   {"text": "failed", "status": "failed"}]


def _status_of(node_map, fn: str, column: str, cells: list[dict[str, object]]) -> list[dict[str, str]]:
    """`fn(cell, column)` (cellStatus or fileCellStatus) of each cell, run by Node."""
    return node_map(RESULTS_JS, fn, [[c, column] for c in cells])


def test_an_ett_cell_shows_a_short_run_in_seconds_or_minutes_not_zero_hours(node_map) -> None:
    live = _status_of(node_map, "cellStatus", "ett_h", [
        {"value": 0.004, "n": 1, "state": "succeeded"},  # 14.4 s
        {"value": 0.05, "std": 0.01, "n": 2, "state": "succeeded"},  # 3 min ± 36 s, in the mean's unit
        {"value": 6.0, "state": "succeeded"},
    ])
    assert [c["text"] for c in live] == ["14.4 s (n=1)", "3 min ± 0.6 min (n=2)", "6.00 h"]
    files = _status_of(node_map, "fileCellStatus", "ett_h", [{"mean": 0.004, "std": 0.0, "n": 2}, {"applicable": False}])
    assert [c["text"] for c in files] == ["14.4 s ± 0 s (n=2)", "N/A"]
    # other columns are unchanged
    assert _status_of(node_map, "cellStatus", "msr", [{"value": 0.004, "n": 1}])[0]["text"] == "0.004 (n=1)"
