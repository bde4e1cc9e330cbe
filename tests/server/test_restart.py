"""Jobs survive a stop of the service: an adapt resumes from its checkpoint in the same MLflow
run, a job that cannot resume fails with the reason, and so after `kill -9` of a worker.

The first two tests share one scenario on a real stack (`cenav-cli up` in a subprocess:
MLflow, Ray, API): an adapt and an evaluation run, the stack gets SIGINT, and starts again on
the same data folder.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest

from server.db.store import Store

_UP_TIMEOUT_S = 240.0  # [s] MLflow + Ray + migrations on two loaded cores
_STOP_TIMEOUT_S = 90.0  # [s] SIGINT → every job checkpointed or failed, the stack gone
_ITERATIONS = 10  # PPO iterations of the adapt (8 envs: well under a second each)
_STOP_AT = 3  # SIGINT once the adapt reported this iteration


def _adapt_ready() -> bool:
    try:
        import cenav.rl.adapt  # noqa: F401
    except ImportError:
        return False
    return True


needs_adapt = pytest.mark.skipif(not _adapt_ready(), reason="cenav.rl.adapt (and its imports) not built")


def free_port() -> int:
    """A free loopback port in 20000-32767: above Ray's worker ports (10002-19999) and below
    the kernel's ephemeral range (32768-60999 on Linux). The stack restarts on the same
    ports. A port from bind(0) lies in the ephemeral range, and while the first stack was
    down, the kernel gave it to an outgoing connection (the other test worker's): the second
    `up` failed with "address already in use"."""
    import random
    import socket

    for _ in range(200):
        port = random.randrange(20000, 32768)
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    raise RuntimeError("no free loopback port in 20000-32767")


@contextmanager
def _stack(data_dir: Path, ports: dict[str, int], log: Path) -> Iterator[str]:
    """`cenav-cli up` on `data_dir`; yields the API URL; SIGINT on exit (must end with status 0)."""
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_API_TOKEN",
                                                             "CENAV_MLFLOW_URI", "CENAV_DATABASE_URL")}
    env.update(CENAV_DATA_DIR=str(data_dir), CENAV_PORT=str(ports["api"]), CENAV_MLFLOW_PORT=str(ports["mlflow"]),
               CENAV_VIEWER_PORT=str(ports["viewer"]), CENAV_RAY_NUM_CPUS="2", OMP_NUM_THREADS="1")
    cli = Path(sys.executable).parent / "cenav-cli"
    with log.open("wb") as out:
        proc = subprocess.Popen([str(cli), "up"], env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + _UP_TIMEOUT_S
        while "CE-Nav is up" not in log.read_text() and time.monotonic() < deadline:
            assert proc.poll() is None, f"cenav-cli up exited {proc.returncode}:\n{log.read_text()[-3000:]}"
            time.sleep(0.5)
        assert "CE-Nav is up" in log.read_text(), f"not up after {_UP_TIMEOUT_S:.0f} s:\n{log.read_text()[-3000:]}"
        yield f"http://127.0.0.1:{ports['api']}"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=_STOP_TIMEOUT_S) == 0, log.read_text()[-3000:]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def _job(api: str, job_id: str) -> dict[str, Any]:
    return httpx.get(f"{api}/api/jobs/{job_id}", timeout=10).json()


def _submit(api: str, kind: str, spec: dict[str, Any]) -> str:
    resp = httpx.post(f"{api}/api/jobs", json={"kind": kind, "spec": spec}, timeout=30)
    assert resp.status_code == 201, resp.text
    return resp.json()["id"]


def _iteration(job: dict[str, Any]) -> int:
    words = job.get("message", "").split()
    return int(words[1]) if len(words) > 1 and words[0] == "iteration" and words[1].isdigit() else 0


def _wait(api: str, job_id: str, done: Any, timeout: float, what: str) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    job = _job(api, job_id)
    while not done(job):
        assert time.monotonic() < deadline, f"{what}: job still {job}"
        assert job["state"] not in ("failed", "cancelled", "succeeded") or done(job), job
        time.sleep(0.5)
        job = _job(api, job_id)
    return job


@pytest.fixture(scope="module")
def restarted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Adapt + evaluate running, SIGINT, start again, wait for the adapt; what each step saw."""
    from mlflow import MlflowClient

    root = tmp_path_factory.mktemp("restart")
    data = root / "data"
    ports = {"api": free_port(), "mlflow": free_port(), "viewer": free_port()}
    seen: dict[str, Any] = {"root": root}
    with _stack(data, ports, root / "first.log") as api:
        adapt = _submit(api, "adapt", {"robot": "go2", "variant": "pure-rl", "iterations": _ITERATIONS,
                                       "num_envs": 8})
        evaluate = _submit(api, "evaluate", {"robot": "go2", "policy": "dwa", "suite": "paper"})
        _wait(api, evaluate, lambda j: j["state"] == "running", 180, "evaluate start")
        before = _wait(api, adapt, lambda j: _iteration(j) >= _STOP_AT, 240, "adapt iterations")
        assert _job(api, evaluate)["state"] == "running", "the evaluation ended before the stop"
        seen["run_id"] = before["mlflow_run_id"]
    store = Store(f"sqlite:///{(data / 'cenav.db').resolve()}")
    seen["adapt_stopped"], seen["eval_stopped"] = store.get_job(adapt), store.get_job(evaluate)
    with _stack(data, ports, root / "second.log") as api:
        seen["adapt_done"] = _wait(api, adapt, lambda j: j["state"] == "succeeded", 300, "resumed adapt")
        seen["eval_after"] = _job(api, evaluate)
        client = MlflowClient(tracking_uri=f"http://127.0.0.1:{ports['mlflow']}")
        seen["adapt_run"] = client.get_run(seen["run_id"])
        seen["eval_run"] = client.get_run(seen["eval_stopped"].mlflow_run_id)
        seen["curves"] = {name: [(m.step, m.value) for m in client.get_metric_history(seen["run_id"], name)]
                          for name in ("loss/ppo", "time/train_s", "val/sr")}
    seen["events"] = {j: [(e.type, e.data) for e in store.events_after(0, job_id=j, limit=100_000)]
                      for j in (adapt, evaluate)}
    seen["ids"] = {"adapt": adapt, "evaluate": evaluate}
    store.dispose()
    return seen


@pytest.mark.slow
@needs_adapt
def test_an_adapt_stopped_with_the_service_resumes_from_its_checkpoint_in_the_same_mlflow_run(
    restarted: dict[str, Any],
) -> None:
    adapt_id = restarted["ids"]["adapt"]
    stopped = restarted["adapt_stopped"]
    assert stopped.state == "queued" and stopped.dispatched_at is None, (stopped.state, stopped.message)
    assert "resumes from its checkpoint" in stopped.message
    ckpt = restarted["root"] / "data" / "jobs" / adapt_id / "out" / "checkpoints" / "last.pt"
    assert ckpt.is_file()

    done = restarted["adapt_done"]
    assert done["mlflow_run_id"] == restarted["run_id"]  # the same run, continued
    assert restarted["adapt_run"].info.status == "FINISHED"
    events = restarted["events"][adapt_id]
    resumed = [d for t, d in events if t == "resumed"]
    assert len(resumed) == 1 and resumed[0]["iteration"] >= _STOP_AT, events
    assert resumed[0]["mlflow_run_id"] == restarted["run_id"]
    states = [d["state"] for t, d in events if t == "state"]
    assert states == ["queued", "running", "queued", "running", "succeeded"], states

    # one continuous curve: every iteration once, in order, no restart at step 0 or 1
    steps = [s for s, _ in restarted["curves"]["loss/ppo"]]
    assert sorted(steps) == list(range(1, _ITERATIONS + 1)), steps
    train_s = [v for _, v in sorted(restarted["curves"]["time/train_s"])]
    assert train_s == sorted(train_s)  # training time accumulates across the stop
    assert [s for s, _ in restarted["curves"]["val/sr"]][-1] == _ITERATIONS


@needs_adapt
def test_an_evaluation_stopped_with_the_service_fails_with_the_reason_and_its_run_is_not_running(
    restarted: dict[str, Any],
) -> None:
    stopped = restarted["eval_stopped"]
    assert stopped.state == "failed"
    assert "service stopped" in stopped.error and "cannot resume" in stopped.error, stopped.error
    assert restarted["eval_after"]["state"] == "failed"  # the restart does not revive it
    assert restarted["eval_run"].info.status in ("FAILED", "KILLED")


# ---- kill -9 of a worker: the dispatcher's worker-death path applies the same rule ----


@pytest.fixture
def live(ray_session: None, mlflow_uri: str, tmp_path: Path) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from server.app import create_app
    from server.settings import Settings

    settings = Settings(data_dir=tmp_path / "data", mlflow_uri=mlflow_uri, dispatch=True, api_token=None,
                        max_running_jobs=2, cancel_grace_s=5.0, poll_interval_s=0.2)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        yield client
        client.app.state.dispatcher.stop(kill_running=True)  # type: ignore[attr-defined]


@pytest.mark.slow
@needs_adapt
def test_a_killed_adapt_worker_requeues_the_job_which_resumes_from_its_checkpoint(
    live: Any, mlflow_uri: str
) -> None:
    import ray
    from mlflow import MlflowClient

    from server.dispatcher import NAMESPACE, actor_name

    body = {"kind": "adapt", "spec": {"robot": "go2", "variant": "pure-rl", "iterations": 100000, "num_envs": 8}}
    job_id = live.post("/api/jobs", json=body).json()["id"]
    ckpt = Path(live.app.state.settings.jobs_dir) / job_id / "out" / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 240
    while not ckpt.is_file():  # the periodic checkpoint (every 10 iterations)
        assert time.monotonic() < deadline, live.get(f"/api/jobs/{job_id}").json()
        time.sleep(0.5)
    first = live.get(f"/api/jobs/{job_id}").json()
    actor = ray.get_actor(actor_name(job_id), namespace=NAMESPACE)
    os.kill(ray.get(actor.pid.remote(), timeout=30), signal.SIGKILL)

    store = live.app.state.store
    deadline = time.monotonic() + 240
    while not any(e.type == "resumed" for e in store.events_after(0, job_id=job_id, limit=100_000)):
        job = live.get(f"/api/jobs/{job_id}").json()
        assert job["state"] in ("queued", "running") and time.monotonic() < deadline, job
        time.sleep(0.5)
    events = store.events_after(0, job_id=job_id, limit=100_000)
    requeued = [e.data for e in events if e.type == "state" and e.data.get("state") == "queued"][-1]
    assert "worker died" in requeued["reason"] and "resumes from its checkpoint" in requeued["reason"]
    resumed = next(e.data for e in events if e.type == "resumed")
    assert resumed["iteration"] >= 10 and resumed["mlflow_run_id"] == first["mlflow_run_id"]
    assert MlflowClient(tracking_uri=mlflow_uri).get_run(first["mlflow_run_id"]).info.status == "RUNNING"
    deadline = time.monotonic() + 240
    while not live.get(f"/api/jobs/{job_id}").json()["message"].startswith("iteration "):  # training again
        assert time.monotonic() < deadline, live.get(f"/api/jobs/{job_id}").json()
        time.sleep(0.3)
    live.post(f"/api/jobs/{job_id}/cancel")
    deadline = time.monotonic() + 30
    while live.get(f"/api/jobs/{job_id}").json()["state"] != "cancelled":
        assert time.monotonic() < deadline
        time.sleep(0.5)
    assert MlflowClient(tracking_uri=mlflow_uri).get_run(first["mlflow_run_id"]).info.status == "KILLED"
    message = live.get(f"/api/jobs/{job_id}").json()["message"]  # the seconds are this worker's only
    assert " s of this attempt, which resumed an earlier one (" in message, message


# ---- reconcile at start, MLflow runs of lost jobs, crash loops (no worker needed) ----


def test_reconcile_requeues_a_lost_adapt_with_a_checkpoint_and_fails_the_others_ending_their_runs(
    ray_session: None, mlflow_uri: str, tmp_path: Path
) -> None:
    from mlflow import MlflowClient

    from server.db.session import upgrade_schema
    from server.db.store import JobDraft
    from server.dispatcher import Dispatcher, checkpoint_path

    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    jobs_dir = tmp_path / "jobs"
    client = MlflowClient(tracking_uri=mlflow_uri)
    exp = client.create_experiment(f"reconcile-{tmp_path.name}")
    kinds = {"with_ckpt": "adapt", "no_ckpt": "adapt", "evaluate": "evaluate"}
    drafts = [JobDraft(kind=kind, spec={}, id=f"j-{name}") for name, kind in kinds.items()]
    runs = {}
    for job in store.create_jobs(drafts):
        runs[job.id] = client.create_run(exp).info.run_id  # RUNNING, as a worker left it
        store.mark_running(job.id, runs[job.id])
    ckpt = checkpoint_path(jobs_dir, "j-with_ckpt")
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(b"checkpoint")

    dispatcher = Dispatcher(store, None, jobs_dir=jobs_dir, tracking_uri=mlflow_uri)
    assert sorted(dispatcher.reconcile()) == ["j-evaluate", "j-no_ckpt", "j-with_ckpt"]
    again = store.get_job("j-with_ckpt")
    assert again.state == "queued" and again.dispatched_at is None and "resumes" in again.message
    assert client.get_run(runs["j-with_ckpt"]).info.status == "SCHEDULED"  # waits to be continued
    for job_id, why in (("j-no_ckpt", "no checkpoint"), ("j-evaluate", "cannot resume")):
        job = store.get_job(job_id)
        assert job.state == "failed" and why in job.error, job.error
        assert client.get_run(runs[job_id]).info.status == "FAILED"  # not RUNNING forever


def test_a_job_whose_worker_keeps_dying_is_failed_instead_of_resumed_forever(tmp_path: Path) -> None:
    from server.db.session import upgrade_schema
    from server.db.store import JobDraft
    from server.dispatcher import MAX_WORKER_DEATHS, Dispatcher, checkpoint_path

    url = f"sqlite:///{tmp_path / 'jobs.db'}"
    upgrade_schema(url)
    store = Store(url)
    (job,) = store.create_jobs([JobDraft(kind="adapt", spec={}, id="j-crashy")])
    ckpt = checkpoint_path(tmp_path / "jobs", job.id)
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(b"checkpoint")
    dispatcher = Dispatcher(store, None, jobs_dir=tmp_path / "jobs", tracking_uri="http://127.0.0.1:9")
    states = []
    for _ in range(MAX_WORKER_DEATHS):
        store.mark_running(job.id, None)
        states.append(dispatcher._lost(job.id, "the worker died (test)", died=True))
    assert states == ["queued"] * (MAX_WORKER_DEATHS - 1) + ["failed"]
    assert f"died {MAX_WORKER_DEATHS} times" in store.get_job(job.id).error
