"""The service client against a real API on loopback: `$CENAV_PORT` picks the default server,
and `results` prints the paper values and tells failed cells from pending ones."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.cli.results import cell_text
from cenav.cli.service import default_server

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Idle:
    url: str
    port: int
    db_url: str


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def idle(idle_api, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Idle]:
    """The API (no dispatcher: jobs stay queued) under uvicorn on a free loopback port."""
    with idle_api(tmp_path_factory.mktemp("client")) as api:
        yield Idle(api.url, api.port, api.db_url)


def test_the_default_server_is_loopback_at_cenav_port(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("CENAV_SERVER", raising=False)
    monkeypatch.setenv("CENAV_PORT", "9123")
    assert default_server() == "http://127.0.0.1:9123"
    monkeypatch.setenv("CENAV_SERVER", "http://127.0.0.1:7000")
    assert default_server() == "http://127.0.0.1:7000"  # an explicit URL wins
    monkeypatch.delenv("CENAV_SERVER")
    monkeypatch.delenv("CENAV_PORT")
    assert default_server() == "http://127.0.0.1:8765"


def test_jobs_without_server_reaches_the_api_on_cenav_port(idle: Idle, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("CENAV_SERVER", raising=False)
    monkeypatch.setenv("CENAV_PORT", str(idle.port))
    out = CliRunner().invoke(_app, ["jobs", "--json"])
    assert out.exit_code == 0, out.output
    assert '"total"' in out.output


def test_a_bad_cenav_port_is_one_error_line_and_exit_2() -> None:
    env = {k: v for k, v in os.environ.items() if k != "CENAV_SERVER"}
    env["CENAV_PORT"] = "eighty"
    proc = subprocess.run([sys.executable, "-c", "from cenav.cli.main import app; app()", "jobs"],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: CENAV_PORT") and "'eighty'" in lines[0]


def test_cell_text_tells_failed_pending_running_and_absent_apart() -> None:
    texts = {state: cell_text({"value": None, "paper": 0.64, "job_id": "j", "state": state})
             for state in ("failed", "cancelled", "queued", "running")}
    assert texts == {"failed": "failed [0.64]", "cancelled": "cancelled [0.64]",
                     "queued": "pending [0.64]", "running": "running [0.64]"}
    assert cell_text({"value": None, "paper": None, "job_id": None, "state": None}) == "–"
    assert cell_text({"value": 0.81, "paper": 0.8575, "job_id": "j", "state": "succeeded"}) == "0.8100 [0.8575]"


def test_results_prints_paper_values_in_brackets_and_failed_cells(idle: Idle) -> None:
    from server.db.store import Store

    resp = httpx.post(f"{idle.url}/api/jobs", json={"kind": "experiment", "spec": {"table": "main", "minutes": 1}})
    assert resp.status_code == 201, resp.text
    table = httpx.get(f"{idle.url}/api/results", params={"table": "main"}).json()
    dwa = next(r for r in table["rows"] if r["method"] == "DWA")
    assert dwa["cells"]["msr"]["state"] == "queued"
    Store(idle.db_url).finish(dwa["cells"]["msr"]["job_id"], "failed", error="worker lost")
    table = httpx.get(f"{idle.url}/api/results", params={"table": "main"}).json()
    cells = {r["method"]: r["cells"]["msr"] for r in table["rows"]}
    assert cells["DWA"]["state"] == "failed" and cells["Ours"]["state"] == "queued"

    out = CliRunner().invoke(_app, ["results", "--table", "main", "--server", idle.url], env={"COLUMNS": "200"})
    assert out.exit_code == 0, out.output
    assert "main (measured [paper])" in out.output  # not eaten as rich markup
    lines = {line.split("│")[1].strip(): line for line in out.output.splitlines() if line.count("│") > 2}
    assert "failed [0.64]" in lines["DWA"]
    assert "pending [0.8575]" in lines["Ours"]
    assert out.output.count("main (measured [paper])") == 1
