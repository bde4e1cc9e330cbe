"""What a finished job records: each artifact listed once, each metric logged once per step."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from workers.reporter import ServiceReporter


def test_an_artifact_reported_twice_is_listed_once(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={})])
    out_dir = tmp_path / "out"
    (out_dir / "checkpoints").mkdir(parents=True)
    ckpt = out_dir / "checkpoints" / "last.pt"
    ckpt.write_bytes(b"x")
    reporter = ServiceReporter(job.id, store, None, out_dir)
    reporter.artifact(ckpt, "checkpoint")  # the entry point's own report
    reporter.artifact(ckpt, "checkpoint")  # the worker's report of the outcome's files
    reporter.artifact(out_dir / "report.json", "file")
    listed = store.get_job(job.id).artifacts  # type: ignore[union-attr]
    assert [a["path"] for a in listed] == ["checkpoints/last.pt", "report.json"]


def test_the_reporter_knows_which_metrics_the_entry_point_logged(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    (job,) = store.create_jobs([JobDraft(kind="evaluate", spec={})])
    reporter = ServiceReporter(job.id, store, None, tmp_path)
    reporter.metric("msr", 0.5)
    assert reporter.reported == {"msr"}


def test_an_iterations_metrics_are_in_the_database_with_the_progress_they_led_to(tmp_path: Path) -> None:
    """An adapt reports an iteration's metrics in one burst, then its progress; the dispatcher
    sizes a cancel's grace from the stored time/collect_s and time/update_s."""
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={})])
    reporter = ServiceReporter(job.id, store, None, tmp_path)
    for name, value in (("loss/ppo", 0.1), ("time/collect_s", 9.0), ("time/update_s", 11.0)):
        reporter.metric(name, value, step=1)  # the first one is written at once, the rest wait
    reporter.progress(0.0025, "iteration 1")
    assert store.get_job(job.id).metrics == {"loss/ppo": 0.1, "time/collect_s": 9.0,  # type: ignore[union-attr]
                                             "time/update_s": 11.0}


def test_a_progress_message_held_back_by_the_period_is_written_at_the_next_cancel_check(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two progress calls inside one period: the second waits, and the worker's next
    should_stop after the period writes it (not the next iteration's progress call)."""
    import workers.reporter

    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={})])
    store.mark_running(job.id, None)
    reporter = ServiceReporter(job.id, store, None, tmp_path)
    reporter.progress(0.0, "building the environments")  # the first one is written at once
    monkeypatch.setattr(workers.reporter, "_PROGRESS_PERIOD_S", 1e6)  # from now on the period never ends: held
    reporter.progress(0.0025, "iteration 1")
    reporter.should_stop()
    assert store.get_job(job.id).message == "building the environments"  # type: ignore[union-attr]
    monkeypatch.setattr(workers.reporter, "_PROGRESS_PERIOD_S", 0.0)  # the period is over
    assert not reporter.should_stop()
    assert store.get_job(job.id).message == "iteration 1"  # type: ignore[union-attr]


@pytest.fixture
def live(ray_session: None, mlflow_uri: str, tmp_path: Path) -> Iterator[TestClient]:
    from server.app import create_app
    from server.settings import Settings

    settings = Settings(data_dir=tmp_path / "data", mlflow_uri=mlflow_uri, dispatch=True, api_token=None,
                        max_running_jobs=1, poll_interval_s=0.2)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        yield client
        client.app.state.dispatcher.stop(kill_running=True)  # type: ignore[attr-defined]


def test_an_evaluate_job_logs_each_metric_once_and_lists_each_file_once(live: TestClient, mlflow_uri: str) -> None:
    from mlflow import MlflowClient

    resp = live.post("/api/jobs", json={"kind": "evaluate", "spec": {"robot": "go2", "policy": "dwa", "suite": "smoke"}})
    assert resp.status_code == 201, resp.text
    job_id = resp.json()["id"]
    deadline = time.monotonic() + 240
    job = resp.json()
    while job["state"] not in ("succeeded", "failed", "cancelled") and time.monotonic() < deadline:
        time.sleep(0.3)
        job = live.get(f"/api/jobs/{job_id}").json()
    assert job["state"] == "succeeded", job
    paths = [a["path"] for a in job["artifacts"]]
    assert len(paths) == len(set(paths)) and "report.json" in paths, paths
    history = MlflowClient(tracking_uri=mlflow_uri).get_metric_history(job["mlflow_run_id"], "msr")
    assert len(history) == 1, [(m.step, m.value) for m in history]
