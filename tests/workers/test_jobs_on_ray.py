"""Jobs on a real Ray instance with a real MLflow server: run, cancel, worker death, reconcile."""

from __future__ import annotations

import os
import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.db.session import upgrade_schema
from server.db.store import JobDraft, Store
from server.dispatcher import Dispatcher
from server.settings import Settings
from workers.actor import JobActor
from workers.context import WorkerContext


def _adapt_ready() -> bool:
    try:
        import cenav.rl.adapt  # noqa: F401
    except ImportError:
        return False
    return True


needs_adapt = pytest.mark.skipif(not _adapt_ready(), reason="cenav.rl.adapt (and its imports) not built")


def _sqlite_store(tmp_path: Path) -> tuple[str, Store]:
    """A migrated SQLite job store in `tmp_path`: (its URL, the store)."""
    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    return url, Store(url)


def test_reconcile_fails_a_job_the_db_says_running_that_ray_does_not_run(
    ray_session: None, tmp_path: Path
) -> None:
    url, store = _sqlite_store(tmp_path)
    running, dispatched = store.create_jobs([JobDraft(kind="adapt", spec={}), JobDraft(kind="adapt", spec={})])
    store.mark_running(running.id, None)
    store.mark_dispatched(dispatched.id, "gone")
    ctx = WorkerContext(url, "http://127.0.0.1:9", "cenav", str(tmp_path / "jobs"))
    lost = Dispatcher(store, JobActor, (ctx,), jobs_dir=ctx.jobs_dir, tracking_uri=ctx.tracking_uri).reconcile()
    assert lost == [running.id]
    failed = store.get_job(running.id)
    assert failed is not None and failed.state == "failed" and "worker lost" in (failed.error or "")
    again = store.get_job(dispatched.id)
    assert again is not None and again.state == "queued" and again.dispatched_at is None  # re-dispatched


@pytest.fixture
def live(ray_session: None, mlflow_uri: str, tmp_path: Path) -> Iterator[TestClient]:
    settings = Settings(data_dir=tmp_path / "data", mlflow_uri=mlflow_uri, dispatch=True, api_token=None,
                        max_running_jobs=2, cancel_grace_s=5.0, poll_interval_s=0.2)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:  # a trusted Host
        yield client
        client.app.state.dispatcher.stop(kill_running=True)  # type: ignore[attr-defined]


def _wait_state(client: TestClient, job_id: str, states: set[str], timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    job = client.get(f"/api/jobs/{job_id}").json()
    while job["state"] not in states and time.monotonic() < deadline:
        time.sleep(0.3)
        job = client.get(f"/api/jobs/{job_id}").json()
    return job


def _long_adapt(client: TestClient) -> dict:
    body = {"kind": "adapt", "spec": {"robot": "go2", "variant": "pure-rl", "iterations": 100000, "num_envs": 8}}
    resp = client.post("/api/jobs", json=body)
    assert resp.status_code == 201, resp.text
    return resp.json()


@needs_adapt
def test_cancel_of_a_running_job_ends_it_cancelled_within_10_s_keeping_its_logs(live: TestClient) -> None:
    job = _long_adapt(live)
    assert _wait_state(live, job["id"], {"running"}, 120)["state"] == "running"
    asked = time.monotonic()
    live.post(f"/api/jobs/{job['id']}/cancel")
    done = _wait_state(live, job["id"], {"cancelled", "failed", "succeeded"}, 15)
    assert done["state"] == "cancelled"
    assert time.monotonic() - asked < 10.0
    lines = live.get(f"/api/jobs/{job['id']}/logs").json()["lines"]
    said = [ln for ln in lines if " server.api: " in ln]  # the request is in the log, beside the worker's lines
    assert len(said) == 1 and said[0].endswith("INFO server.api: cancel requested; it stops at its next check"), lines
    assert lines.index(said[0]) > 0  # after the worker's own first lines: the job had started


@needs_adapt
def test_a_cancel_inside_an_iteration_abandons_it_and_a_retry_continues_from_the_iteration_before(
    live: TestClient,
) -> None:
    from cenav.rl.checkpoint import resume_point

    spec = {"robot": "go2", "variant": "pure-rl", "iterations": 8, "num_envs": 128}
    first = live.post("/api/jobs", json={"kind": "adapt", "spec": spec}).json()["id"]
    deadline = time.monotonic() + 180
    job = live.get(f"/api/jobs/{first}").json()
    while re.match(r"iteration \d+ ", job["message"]) is None and time.monotonic() < deadline:  # one is done
        assert job["state"] in ("queued", "running"), job
        time.sleep(0.1)
        job = live.get(f"/api/jobs/{first}").json()
    assert re.match(r"iteration \d+ ", job["message"]), f"no iteration done within 180 s: {job}"
    live.post(f"/api/jobs/{first}/cancel")  # iteration 2 (128 envs x 24 steps, about 2 s) or a later one has begun
    done = _wait_state(live, first, {"cancelled", "failed", "succeeded"}, 60)
    assert done["state"] == "cancelled", done
    # which iteration the cancel lands in depends on the machine's load: inside one (abandoned, the
    # checkpoint holds the one before), or, rarely, between two (the checkpoint holds the one done)
    inside = re.search(r"adapt cancelled during iteration (\d+), which was abandoned; the checkpoint holds "
                       r"iteration (\d+)\)", done["message"])
    between = re.search(r"adapt cancelled at iteration (\d+)\)", done["message"])
    assert (inside is None) != (between is None), done["message"]
    held = int(inside[2]) if inside is not None else int(between[1])  # type: ignore[index]
    assert inside is None or int(inside[1]) == held + 1, done["message"]
    assert 1 <= held < spec["iterations"], done["message"]
    jobs_dir = Path(live.app.state.settings.jobs_dir)  # type: ignore[attr-defined]
    assert resume_point(jobs_dir / first / "out" / "checkpoints" / "last.pt").iteration == held

    retry = live.post(f"/api/jobs/{first}/retry").json()["id"]
    done = _wait_state(live, retry, {"cancelled", "failed", "succeeded"}, 240)
    assert done["state"] == "succeeded", done
    steps = sorted(p["step"] for p in live.get(f"/api/jobs/{retry}/metrics").json()["metrics"]["loss/ppo"])
    assert steps == list(range(held + 1, spec["iterations"] + 1)), steps  # the iterations after the checkpoint, once each
    assert any(f"continues adapt job {first}" in ln for ln in live.get(f"/api/jobs/{retry}/logs").json()["lines"])

    fresh = live.post(f"/api/jobs/{first}/retry", params={"fresh": "true"}).json()["id"]
    store: Store = live.app.state.store  # type: ignore[attr-defined]
    assert "resume_from_job" not in (store.get_job(fresh).inputs or {})  # type: ignore[union-attr]
    live.post(f"/api/jobs/{fresh}/cancel")


@needs_adapt
def test_killing_the_worker_process_fails_the_job_with_the_reason(live: TestClient) -> None:
    import ray

    from server.dispatcher import NAMESPACE, actor_name

    job = _long_adapt(live)
    assert _wait_state(live, job["id"], {"running"}, 120)["state"] == "running"
    actor = ray.get_actor(actor_name(job["id"]), namespace=NAMESPACE)
    os.kill(ray.get(actor.pid.remote(), timeout=30), signal.SIGKILL)
    done = _wait_state(live, job["id"], {"cancelled", "failed", "succeeded"}, 30)
    assert done["state"] == "failed"
    assert "worker lost" in done["error"]
    last = live.get(f"/api/jobs/{job['id']}/logs").json()["lines"][-1]  # said where the worker's lines are
    assert "server.dispatcher: failed: worker lost: the worker died" in last, last


def test_an_adapt_job_asking_for_more_cpus_than_the_cluster_has_fails_saying_so(live: TestClient) -> None:
    body = {"kind": "adapt", "spec": {"robot": "go2", "variant": "pure-rl", "iterations": 1, "num_envs": 8,
                                      "threads": 64}}
    resp = live.post("/api/jobs", json=body)
    assert resp.status_code == 201, resp.text
    done = _wait_state(live, resp.json()["id"], {"cancelled", "failed", "succeeded"}, 30)
    assert done["state"] == "failed"  # not pending in Ray forever
    assert "asks for 64 CPUs (spec.threads); the Ray cluster has 2" in done["error"]


def _deaf_worker() -> type:
    """A worker class that starts its job and never polls for a cancel (a hung entry point);
    built here so that Ray pickles it by value (the test module is not importable in a worker)."""

    class DeafWorker:
        def __init__(self, database_url: str) -> None:
            self.store = Store(database_url)

        def run(self, job_id: str) -> str:
            self.store.mark_running(job_id, None)
            time.sleep(600)
            return "succeeded"

        def join(self) -> None:
            return None

        def suspend(self) -> None:
            return None

    return DeafWorker


def test_a_worker_that_ignores_a_cancel_is_killed_after_the_grace_and_the_job_log_says_so(
    ray_session: None, tmp_path: Path
) -> None:
    import ray

    url, store = _sqlite_store(tmp_path)
    (job,) = store.create_jobs([JobDraft(kind="evaluate", spec={})])
    jobs_dir = tmp_path / "jobs"
    dispatcher = Dispatcher(store, ray.remote(_deaf_worker()), (url,), jobs_dir=jobs_dir,
                            tracking_uri="http://127.0.0.1:9", cancel_grace_s=1.0, poll_interval_s=0.1)
    dispatcher.start()
    try:
        deadline = time.monotonic() + 60
        while store.get_job(job.id).state != "running" and time.monotonic() < deadline:  # type: ignore[union-attr]
            time.sleep(0.1)
        store.request_cancel(job.id)
        while store.get_job(job.id).state == "running" and time.monotonic() < deadline:  # type: ignore[union-attr]
            time.sleep(0.1)
    finally:
        dispatcher.stop(kill_running=True, suspend=False)
    done = store.get_job(job.id)
    assert done is not None and done.state == "cancelled"
    said = "the worker did not stop within 1 s of the cancel, so it was killed; it had written no checkpoint"
    assert said in done.message
    assert f"server.dispatcher: cancelled: {said}" in (jobs_dir / job.id / "job.log").read_text()
