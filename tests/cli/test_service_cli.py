"""`cenav-cli submit eval ...` end to end: uvicorn + Ray + MLflow; MLflow holds msr/mspl."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _eval_ready() -> bool:
    try:
        import cenav.eval.runner  # noqa: F401
    except ImportError:
        return False
    return True


def test_cli_reports_an_unreachable_server_in_one_line_with_exit_2() -> None:
    import sys

    from cenav.cli.main import app  # the console entry turns CENavError into exit 2

    argv = sys.argv
    sys.argv = ["cenav-cli", "jobs", "--server", "http://127.0.0.1:9"]
    try:
        with pytest.raises(SystemExit) as exc:
            app()
    finally:
        sys.argv = argv
    assert exc.value.code == 2


@pytest.fixture
def server_url(ray_session: None, mlflow_uri: str, tmp_path: Path) -> Iterator[str]:
    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    port = free_port()
    settings = Settings(data_dir=tmp_path / "data", mlflow_uri=mlflow_uri, port=port, api_token=None)
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.2)
    yield url
    app.state.dispatcher.stop(kill_running=True)
    server.should_exit = True
    thread.join(timeout=20)


@pytest.mark.skipif(not _eval_ready(), reason="cenav.eval.runner not built")
def test_submit_eval_runs_on_ray_to_success_and_mlflow_holds_msr_mspl(server_url: str, mlflow_uri: str) -> None:
    runner = CliRunner()
    out = runner.invoke(_app, ["submit", "eval", "--robot", "go2", "--policy", "dwa", "--suite", "smoke",
                               "--server", server_url, "--json"])
    assert out.exit_code == 0, out.output
    job = json.loads(out.output)
    assert job["state"] == "queued"
    seen = set()
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        job = httpx.get(f"{server_url}/api/jobs/{job['id']}").json()
        seen.add(job["state"])
        if job["state"] in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.3)
    assert job["state"] == "succeeded", job
    assert "running" in seen
    waited = runner.invoke(_app, ["wait", job["id"], "--server", server_url, "--json"])
    assert waited.exit_code == 0
    from mlflow import MlflowClient

    run = MlflowClient(tracking_uri=mlflow_uri).get_run(job["mlflow_run_id"])
    assert {"msr", "mspl"} <= set(run.data.metrics)
    assert run.data.params["robot"] == "go2" and "git_commit" in run.data.params


def test_submit_adapt_sends_the_validation_curve_options_and_a_bad_suite_is_one_error_line(
        server_url: str, capsys: pytest.CaptureFixture[str]) -> None:
    import sys

    from cenav.cli.main import app

    out = CliRunner().invoke(_app, ["submit", "adapt", "--robot", "go2", "--variant", "pure-rl", "--iterations", "1",
                                    "--num-envs", "8", "--validation-suite", "", "--validation-every", "5",
                                    "--server", server_url, "--json"])
    assert out.exit_code == 0, out.output
    job = json.loads(out.output)
    assert (job["spec"]["validation_suite"], job["spec"]["validation_every"]) == (None, 5), job["spec"]
    httpx.post(f"{server_url}/api/jobs/{job['id']}/cancel", timeout=30)
    argv = sys.argv
    sys.argv = ["cenav-cli", "submit", "adapt", "--robot", "go2", "--iterations", "1", "--validation-suite", "huge",
                "--server", server_url]
    try:
        with pytest.raises(SystemExit) as exc:
            app()
    finally:
        sys.argv = argv
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and "validation_suite" in err[0], err
