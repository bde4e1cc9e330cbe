"""`--json` output is strict JSON: an undefined metric is null, never NaN."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.cli.output import finite
from cenav.eval.suite import get_suite, suite_checksum


def _strict(text: str) -> object:
    def refuse(name: str) -> None:
        raise AssertionError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_finite_turns_nan_and_inf_of_python_and_numpy_into_none_and_keeps_the_rest() -> None:
    data = {"a": float("nan"), "b": [float("inf"), -math.inf, 1.5], "c": np.float32("nan"),
            "d": np.int64(3), "e": True, "f": "NaN", "g": (np.float64(0.25),)}
    assert finite(data) == {"a": None, "b": [None, None, 1.5], "c": None, "d": 3, "e": True,
                            "f": "NaN", "g": [0.25]}


def test_eval_json_prints_null_for_a_level_without_pairs(tmp_path: Path) -> None:
    smoke = get_suite("smoke")
    levels = (*smoke.levels, 300)  # a second level whose world holds no start-goal pair
    boxes = np.concatenate([smoke.boxes, smoke.boxes])
    data = smoke.to_json() | {"name": "two-levels", "levels": list(levels),
                              "boxes": boxes.astype(np.float64).tolist()}
    data["checksum"] = suite_checksum("two-levels", smoke.version, smoke.size, levels, boxes,
                                      smoke.start, smoke.goal, smoke.yaw, smoke.level)
    suite = tmp_path / "two-levels.json"
    suite.write_text(json.dumps(data))
    result = CliRunner().invoke(_app, ["eval", "--policy", "dwa", "--robot", "go2", "--suite", str(suite),
                                       "--json"])
    assert result.exit_code == 0, result.output
    report = _strict(result.output)
    assert report["metrics"]["sr_no300"] is None and report["metrics"]["spl_no300"] is None, report["metrics"]
    assert isinstance(report["metrics"]["sr_no100"], float)


def test_a_table_printed_to_a_pipe_keeps_every_cell_whole(tmp_path: Path) -> None:
    (tmp_path / "warehouse-diffdrive-base.yaml").write_text(  # a long name and asymmetric limits: > 80 columns
        "name: warehouse-diffdrive-base\nradius: 0.3\nlimits: {vx: [-0.5, 1.0], vy: 0, vyaw: [-0.75, 1.25]}\n"
        "source: test\n")
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"} | {"CENAV_ROBOTS_DIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", "from cenav.cli.main import app; app()", "robots", "--local"],
                          capture_output=True, text=True, timeout=120, env=env)  # stdout is a pipe
    assert proc.returncode == 0, proc.stderr
    assert "…" not in proc.stdout, proc.stdout  # at Rich's 80 columns the limits were cut to "1.…"
    assert "warehouse-diffdrive-base" in proc.stdout and "-0.75..1.25" in proc.stdout, proc.stdout
