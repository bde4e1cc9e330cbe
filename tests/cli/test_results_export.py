"""`cenav-cli results export` against a real service (uvicorn + Ray + MLflow on loopback):
a finished DWA smoke evaluation becomes a results file with the worker's provenance, and an
experiment with `results_dir` writes its rows' files when the dispatcher fills it."""

from __future__ import annotations

import dataclasses
import json
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.errors import ConfigError
from cenav.results.record import ResultRecord


def free_port() -> int:
    """A free TCP port on loopback."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])

_JOB_TIMEOUT_S = 240.0  # [s] a DWA evaluation on the smoke suite, worker start included


@pytest.fixture
def server(ray_session: None, mlflow_uri: str, tmp_path: Path) -> Iterator[tuple[str, object]]:
    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    port = free_port()
    settings = Settings(data_dir=tmp_path / "data", mlflow_uri=mlflow_uri, port=port, api_token=None,
                        max_running_jobs=1)
    app = create_app(settings)
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while not srv.started:
        assert time.monotonic() < deadline and thread.is_alive(), "the API did not start"
        time.sleep(0.05)
    yield url, app
    app.state.dispatcher.stop(kill_running=True)
    srv.should_exit = True
    thread.join(timeout=20)


def _wait(url: str, job_id: str) -> dict:
    deadline = time.monotonic() + _JOB_TIMEOUT_S
    while time.monotonic() < deadline:
        job = httpx.get(f"{url}/api/jobs/{job_id}").json()
        if job["state"] in ("succeeded", "failed", "cancelled"):
            return job
        time.sleep(0.3)
    raise AssertionError(f"job {job_id} did not finish in {_JOB_TIMEOUT_S} s")


@pytest.mark.slow
def test_a_finished_dwa_evaluation_exports_as_a_results_file(
        server: tuple[str, object], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    url, app = server
    resp = httpx.post(f"{url}/api/jobs", json={"kind": "evaluate",
                                               "spec": {"robot": "go2", "policy": "dwa", "suite": "smoke"}})
    assert resp.status_code == 201, resp.text
    job = _wait(url, resp.json()["id"])
    assert job["state"] == "succeeded", job

    out = CliRunner().invoke(_app, ["results", "export", job["id"], "--out", str(tmp_path / "results") + "/",
                                    "--server", url])
    assert out.exit_code == 0, out.output
    path = tmp_path / "results" / f"dwa-go2-seed0-{job['id']}.json"
    assert out.output.startswith(f"{path}: dwa on go2, mSR ")
    rec = ResultRecord.load(path)
    assert (rec.method, rec.job_id, rec.adapt_job_id, rec.config.variant) == ("dwa", job["id"], None, None)
    assert rec.msr == pytest.approx(job["metrics"]["msr"]) and rec.mspl == pytest.approx(job["metrics"]["mspl"])
    assert [lv.num_obstacles for lv in rec.levels] == [100] and rec.levels[0].episodes == 4
    assert (rec.suite.name, rec.suite.version) == ("smoke", 1) and len(rec.suite.checksum) == 64
    assert rec.machine is not None and rec.machine.cores == os.cpu_count() and rec.machine.device == "cpu"
    assert rec.git_commit not in ("", "unknown") and rec.expert is None and rec.curve == ()
    assert rec.spec["evaluate"]["policy"] == "dwa"

    one = CliRunner().invoke(_app, ["results", "export", job["id"], "--out", str(tmp_path / "one.json"),
                                    "--server", url])
    assert one.exit_code == 0, one.output
    again, first = ResultRecord.load(tmp_path / "one.json"), rec.__class__.from_json(json.loads(path.read_text()))
    assert dataclasses.replace(again, exported_at=first.exported_at) == first  # the same record, exported later

    wrong = CliRunner().invoke(_app, ["results", "export", "nope", "--out", str(tmp_path / "x.json"), "--server", url])
    assert wrong.exit_code != 0 and "404" in str(wrong.exception)
    (tmp_path / "a.json").write_text("{}")
    for bad, said in (("", "--out is empty"),
                      (str(tmp_path / "x.txt"), "a results file ends in .json"),
                      (str(tmp_path / "a.json" / "b.json"),
                       f"cannot write {tmp_path / 'a.json' / 'b.json'}: {tmp_path / 'a.json'} is a file, not a folder"),
                      ("/proc/x.json", "cannot write /proc/x.json: ")):
        refused = CliRunner().invoke(_app, ["results", "export", job["id"], "--out", bad, "--server", url])
        assert isinstance(refused.exception, ConfigError) and said in str(refused.exception), refused.output
    assert not (tmp_path / "x.txt").exists()  # a typo does not become a folder

    # an experiment with results_dir exports its finished rows once the dispatcher fills it
    from server.db.store import JobDraft

    monkeypatch.chdir(tmp_path)  # results_dir is relative to the service's working directory
    store = app.state.store  # type: ignore[attr-defined]
    (exp,) = store.create_jobs([JobDraft(
        kind="experiment", spec={"table": "main", "robot": "go2", "minutes": 1.0, "results_dir": "exported"},
        depends_on=(job["id"],), inputs={"layout": [{"method": "DWA", "adapt_job": None, "eval_job": job["id"]}]})])
    app.state.dispatcher.wake()  # type: ignore[attr-defined]
    done = _wait(url, exp.id)
    assert done["state"] == "succeeded", done
    (exported,) = done["result"]["results"]["files"]
    assert exported == str(tmp_path / "exported" / "main" / path.name)
    assert json.loads(Path(exported).read_text())["job_id"] == job["id"]
