"""The MuJoCo jobs on real Ray + MLflow: POST /api/jobs → planner → dispatcher → Ray worker →
`cenav` → DB + MLflow. A `sysid` job identifies a profile and registers it as a robot; an
`evaluate` job with engine "mujoco" runs its episodes in processes the Ray worker spawns."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


@pytest.fixture(scope="module")
def live(ray_session: None, mlflow_uri: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    tmp = tmp_path_factory.mktemp("sysid")
    settings = Settings(data_dir=tmp / "data", mlflow_uri=mlflow_uri, dispatch=True, api_token=None,
                        max_running_jobs=2, cancel_grace_s=5.0, poll_interval_s=0.2, experiment="sysid")
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:  # a trusted Host
        client.mlflow_uri = mlflow_uri  # type: ignore[attr-defined]
        yield client
        client.app.state.dispatcher.stop(kill_running=True)  # type: ignore[attr-defined]


def _submitted(client: TestClient, spec: dict, kind: str = "sysid") -> str:
    resp = client.post("/api/jobs", json={"kind": kind, "spec": spec})
    assert resp.status_code == 201, resp.text
    return resp.json()["id"]


@pytest.mark.slow
def test_a_sysid_job_identifies_the_mujoco_hummingbird_and_registers_it_as_a_robot(
    live: TestClient, finished_job: Callable[..., dict]
) -> None:
    from mlflow import MlflowClient

    spec = {"name": "bird-id", "mujoco": "hummingbird", "duration": 20, "trials": 16, "source_trials": 2,
            "register_robot": True}
    job = finished_job(live, _submitted(live, spec), timeout=240.0)
    assert job["state"] == "succeeded", job.get("error")
    run = MlflowClient(tracking_uri=live.mlflow_uri).get_run(job["mlflow_run_id"])  # type: ignore[attr-defined]
    metrics = run.data.metrics
    for axis in ("vx", "vy", "vyaw"):
        assert metrics[f"velocity_rms_{axis}_after"] < metrics[f"velocity_rms_{axis}_before"]
    assert metrics["tracking_error_m"] > 0 and metrics["source_tracking_error_m"] > 0
    assert run.data.params["sysid.mujoco"] == "hummingbird"
    kinds = {a["path"]: a["kind"] for a in job["artifacts"]}
    assert kinds.get("bird-id.yaml") == "profile" and kinds.get("log.csv") == "log"
    assert job["result"]["registered"] == "bird-id"
    robot = next(r for r in live.get("/api/robots").json()["items"] if r["name"] == "bird-id")
    assert not robot["builtin"] and robot["limits"]["vx"] == 1.5  # the MuJoCo Hummingbird's limits
    assert robot["tracking_error_m"] == pytest.approx(job["result"]["tracking_error_m"]["identified"], abs=1e-4)
    log = live.get(f"/api/jobs/{job['id']}/logs").json()["lines"]
    assert any("recording 20 s on MuJoCo hummingbird" in line for line in log)


def test_an_uploaded_malformed_csv_fails_the_job_naming_row_and_column(
    live: TestClient, finished_job: Callable[..., dict]
) -> None:
    csv = "timestamp,cmd_vx,cmd_vy,cmd_vyaw,x,y,yaw\n0,0,0,0,0,0,0\n0.1,0,0,nan,0,0,0\n"
    job = finished_job(live, _submitted(live, {"name": "real-bot", "csv": csv, "like": "go2"}), timeout=240.0)
    assert job["state"] == "failed"
    assert "row 2, column 'cmd_vyaw': not a finite number ('nan')" in job["error"]
    lines = live.get(f"/api/jobs/{job['id']}/logs").json()["lines"]
    assert any("not a finite number" in ln for ln in lines), lines
    assert not any("Traceback" in ln for ln in lines), lines  # the user's input error, not our stack


def test_an_evaluate_job_on_the_mujoco_engine_reports_the_levels_it_ran(
    live: TestClient, finished_job: Callable[..., dict]
) -> None:
    from mlflow import MlflowClient

    spec = {"robot": "hummingbird", "policy": "dwa", "suite": "smoke", "engine": "mujoco", "pairs_per_level": 1}
    job = finished_job(live, _submitted(live, spec, kind="evaluate"), timeout=240.0)
    assert job["state"] == "succeeded", job.get("error")
    run = MlflowClient(tracking_uri=live.mlflow_uri).get_run(job["mlflow_run_id"])  # type: ignore[attr-defined]
    assert {"sr_no100", "spl_no100", "msr", "mspl"} <= set(run.data.metrics)
    assert run.data.params["evaluate.engine"] == "mujoco" and run.data.params["evaluate.pairs_per_level"] == "1"
    report = live.get(f"/api/jobs/{job['id']}/artifacts/out/report.json").json()
    assert report["engine"] == "mujoco" and report["pairs_per_level"] == 1 and len(report["outcome"]) == 1
