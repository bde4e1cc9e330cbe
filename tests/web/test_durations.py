"""The dashboard's duration format (web/static/js/dom.js `fmtHours`): hours as the server
sends them, shown in seconds or minutes below 0.1 h, else in hours with 2 decimals (run by
Node on the module itself)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

DOM_JS = Path(__file__).resolve().parents[2] / "web" / "static" / "js" / "dom.js"

pytestmark = pytest.mark.skipif(shutil.which("node") is None, reason="needs Node.js")


def _fmt_hours(calls: list[list[object]]) -> list[str]:
    script = (f"const m = await import({json.dumps(DOM_JS.as_uri())});"
              f"console.log(JSON.stringify({json.dumps(calls)}.map((a) => m.fmtHours(...a))));")
    out = subprocess.run(["node", "--input-type=module", "-e", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_short_durations_read_in_seconds_or_minutes_and_long_ones_in_hours() -> None:
    hours = [0, 0.004, 59.9 / 3600, 60 / 3600, 0.05, 0.0999, 0.1, 1.5, 52]
    assert _fmt_hours([[h] for h in hours]) == [
        "0 s", "14.4 s", "59.9 s", "1 min", "3 min", "6 min", "0.10 h", "1.50 h", "52.00 h"]


def test_a_spread_is_shown_in_its_means_unit_and_a_missing_value_as_a_dash() -> None:
    assert _fmt_hours([[0.01, 0.05], [0.2, 1.5], [None], [""]]) == ["0.6 min", "0.20 h", "–", "–"]
