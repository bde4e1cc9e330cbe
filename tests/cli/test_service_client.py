"""The service client against a real API on loopback: `$CENAV_PORT` picks the default server,
and `results` prints the paper values and tells failed cells from pending ones."""

from __future__ import annotations

import json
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
    assert cell_text({"value": 0.7, "std": 0.2, "n": 3, "paper": 0.8575, "job_id": "j",
                      "state": "succeeded"}) == "0.7000 ± 0.2000 (n=3) [0.8575]"  # mean over seeds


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


def test_experiment_options_become_the_spec_table_as_argument_or_option() -> None:
    from cenav.cli.service import experiment_spec
    from cenav.errors import ConfigError

    spec = experiment_spec(None, "ablation", "go2", 30.0, "results", "0, 1,2", "CE-Nav,CE-Nav pure-rl", 256)
    assert spec == {"table": "ablation", "robot": "go2", "minutes": 30.0, "results_dir": "results",
                    "seeds": [0, 1, 2], "rows": ["CE-Nav", "CE-Nav pure-rl"], "num_envs": 256}
    assert experiment_spec("main", None, "go2", 60.0, None, None, None, None) == {
        "table": "main", "robot": "go2", "minutes": 60.0}  # the service's defaults for the rest
    assert experiment_spec("main", "main", "go2", 60.0, None, None, None, None)["table"] == "main"
    for args, text in (((None, None), "give the table"), (("main", "cross"), "give the table once")):
        with pytest.raises(ConfigError, match=text):
            experiment_spec(*args, "go2", 60.0, None, None, None, None)
    for seeds in ("0,x", "0,,1", "-1", "1.5", ""):
        with pytest.raises(ConfigError, match="--seeds must be comma-separated integers"):
            experiment_spec("main", None, "go2", 60.0, None, seeds, None, None)
    with pytest.raises(ConfigError, match="--rows must be comma-separated row labels"):
        experiment_spec("main", None, "go2", 60.0, None, None, "DWA,", None)


def test_submit_experiment_sends_seeds_rows_and_num_envs(idle: Idle, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the API runs in this process: results_dir is below tmp_path
    out = CliRunner().invoke(_app, ["submit", "experiment", "--table", "ablation", "--robot", "go2", "--minutes", "30",
                                    "--seeds", "0,1,2", "--rows", "CE-Nav,CE-Nav pure-rl", "--results-dir", "results",
                                    "--num-envs", "512", "--server", idle.url, "--json"])
    assert out.exit_code == 0, out.output
    job = httpx.get(f"{idle.url}/api/jobs/{json.loads(out.output)['id']}").json()
    assert {k: job["spec"][k] for k in ("table", "minutes", "seeds", "rows", "results_dir", "num_envs")} == {
        "table": "ablation", "minutes": 30.0, "seeds": [0, 1, 2], "rows": ["CE-Nav", "CE-Nav pure-rl"],
        "results_dir": "results", "num_envs": 512}
    children = [httpx.get(f"{idle.url}/api/jobs/{d}").json() for d in job["depends_on"]]
    assert sorted((c["spec"]["variant"], c["spec"]["seed"], c["spec"]["num_envs"]) for c in children
                  if c["kind"] == "adapt") == [(v, s, 512) for v in ("cenav", "pure-rl") for s in (0, 1, 2)]
    old = CliRunner().invoke(_app, ["submit", "experiment", "main", "--minutes", "1", "--server", idle.url, "--json"])
    assert old.exit_code == 0, old.output  # TABLE as an argument still works


@pytest.mark.parametrize(
    ("args", "start"),
    [
        (["--table", "ablation", "--seeds", "0,x"], "error: --seeds must be comma-separated integers"),
        (["--table", "ablation", "--rows", "CE-Nav,Magic"], "error: 422: "),
        (["--table", "ablation", "--seeds", "1,1"], "error: 422: "),
        (["--table", "ablation", "--results-dir", "/tmp/results"], "error: --results-dir '/tmp/results': give a "
                                                                    "folder relative to the service's working"),
    ],
)
def test_bad_experiment_options_are_one_error_line_and_exit_2(idle: Idle, args: list[str], start: str) -> None:
    proc = subprocess.run([sys.executable, "-c", "from cenav.cli.main import app; app()", "submit", "experiment",
                           *args, "--server", idle.url], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(start), lines
    field = next(f for f in ("seeds", "results-dir", "rows") if f in " ".join(args))
    assert field.replace("-", "_") in lines[0] or field in lines[0]


def test_retry_of_a_cancelled_adapt_continues_from_its_checkpoint_unless_fresh(idle: Idle) -> None:
    from server.db.store import JobDraft, Store

    store = Store(idle.db_url)
    (job,) = store.create_jobs([JobDraft(kind="adapt", robot="go2", spec={
        "robot": "go2", "variant": "pure-rl", "expert": None, "minutes": None, "iterations": 5, "seed": 0,
        "num_envs": 8, "threads": 1})])
    store.request_cancel(job.id)
    jobs_dir = Path(idle.db_url.removeprefix("sqlite:///")).parent / "jobs"
    (jobs_dir / job.id / "out" / "checkpoints").mkdir(parents=True)
    (jobs_dir / job.id / "out" / "checkpoints" / "last.pt").write_bytes(b"a checkpoint")
    runs = {}
    for flags in ([], ["--fresh"]):
        out = CliRunner().invoke(_app, ["retry", job.id, *flags, "--json", "--server", idle.url])
        assert out.exit_code == 0, out.output
        new = json.loads(out.output)
        assert new["retry_of"] == job.id
        runs[tuple(flags)] = store.get_job(new["id"]).inputs or {}  # type: ignore[union-attr]
        if not flags:  # one retry at a time: the second is refused while the first is queued
            again = CliRunner().invoke(_app, ["retry", job.id, "--server", idle.url])
            assert f"already being retried as '{new['id']}' (queued)" in str(again.exception)
            store.request_cancel(new["id"])
    assert runs[()]["resume_from_job"] == job.id
    assert "resume_from_job" not in runs[("--fresh",)]
    store.dispose()


def test_cancel_says_what_it_did_to_a_queued_and_to_an_ended_job(idle: Idle) -> None:
    spec = {"robot": "go2", "policy": "dwa", "suite": "smoke"}
    job = httpx.post(f"{idle.url}/api/jobs", json={"kind": "evaluate", "spec": spec}, timeout=30).json()["id"]
    first = CliRunner().invoke(_app, ["cancel", job, "--server", idle.url])
    again = CliRunner().invoke(_app, ["cancel", job, "--server", idle.url])
    assert first.exit_code == 0 and first.output.strip() == f"cancelled {job}", first.output
    assert again.exit_code == 0 and again.output.strip() == f"job {job} had already ended cancelled; nothing to cancel"
