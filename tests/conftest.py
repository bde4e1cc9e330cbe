"""Shared fixtures: one real Ray instance and one real MLflow server per test session.

Both start only when a test asks for them (`ray_session`, `mlflow_uri`); the service
fixtures build the FastAPI app on SQLite in a temp folder.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Files that hold a `slow` test run first, each file's tests kept together and in order.
    `make test`'s xdist workers take one file at a time (`--dist loadfile
    --no-loadscope-reorder`), so the long files start early and the short ones fill the end
    on both workers."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow_files)  # stable


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def ray_session() -> Iterator[None]:
    """A real local Ray instance (2 CPUs, no dashboard, loopback only) shared by the session."""
    ray = pytest.importorskip("ray")
    from server.embedded_ray import start_embedded_ray

    start_embedded_ray(num_cpus=2)  # on 127.0.0.1 only, as the service's embedded Ray
    yield
    ray.shutdown()


@pytest.fixture(scope="session")
def mlflow_uri(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real MLflow tracking server (SQLite store, served artifacts) on a free loopback port."""
    from server.mlflow_server import start_mlflow_server, stop_process, wait_healthy

    port = free_port()
    proc = start_mlflow_server(Path(tmp_path_factory.mktemp("mlflow")), port)
    uri = f"http://127.0.0.1:{port}"
    try:
        wait_healthy(uri, proc, timeout_s=120)
        yield uri
    finally:
        stop_process(proc)


@dataclass(frozen=True)
class IdleApi:
    """A running API + dashboard (no dispatcher: jobs stay queued) on a loopback port."""

    url: str
    port: int
    db_url: str


@contextmanager
def _serve_idle_api(data_dir: Path, **settings: Any) -> Iterator[IdleApi]:
    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    port = free_port()
    cfg = Settings(data_dir=data_dir, dispatch=False, api_token=None, mlflow_uri="http://127.0.0.1:9",
                   port=port, **settings)
    server = uvicorn.Server(uvicorn.Config(create_app(cfg), host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "the API did not start"
        time.sleep(0.05)
    try:
        yield IdleApi(f"http://127.0.0.1:{port}", port, cfg.db_url)
    finally:
        server.should_exit = True
        thread.join(timeout=20)


@pytest.fixture(scope="session")
def idle_api() -> Callable[..., AbstractContextManager[IdleApi]]:
    """`with idle_api(data_dir, **settings) as api:` the API under uvicorn without a
    dispatcher, for the client and browser tests (`api.url`, `api.port`, `api.db_url`)."""
    return _serve_idle_api


def _wait_finished(client: Any, job_id: str, timeout: float = 120.0) -> dict[str, Any]:
    """Poll GET /api/jobs/ID (a TestClient) until the job ends or `timeout` [s] passes; its JSON."""
    deadline = time.monotonic() + timeout
    job = client.get(f"/api/jobs/{job_id}").json()
    while job["state"] not in {"succeeded", "failed", "cancelled"} and time.monotonic() < deadline:
        time.sleep(0.3)
        job = client.get(f"/api/jobs/{job_id}").json()
    return job


@pytest.fixture(scope="session")
def finished_job() -> Callable[..., dict[str, Any]]:
    """`finished_job(client, job_id, timeout=120.0)`: the job's JSON once it has ended."""
    return _wait_finished
