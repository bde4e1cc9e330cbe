"""The dashboard's duration format (web/static/js/dom.js `fmtHours`): hours as the server
sends them, shown in seconds or minutes below 0.1 h, else in hours with 2 decimals (run by
Node on the module itself)."""

from __future__ import annotations

from pathlib import Path

DOM_JS = Path(__file__).resolve().parents[2] / "web" / "static" / "js" / "dom.js"


def test_short_durations_read_in_seconds_or_minutes_and_long_ones_in_hours(node_map) -> None:
    hours = [0, 0.004, 59.9 / 3600, 60 / 3600, 0.05, 0.0999, 0.1, 1.5, 52]
    assert node_map(DOM_JS, "fmtHours", [[h] for h in hours]) == [
        "0 s", "14.4 s", "59.9 s", "1 min", "3 min", "6 min", "0.10 h", "1.50 h", "52.00 h"]


def test_a_spread_is_shown_in_its_means_unit_and_a_missing_value_as_a_dash(node_map) -> None:
    assert node_map(DOM_JS, "fmtHours", [[0.01, 0.05], [0.2, 1.5], [None], [""]]) == ["0.6 min", "0.20 h", "–", "–"]
