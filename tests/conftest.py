"""Shared fixtures: one real Ray instance and one real MLflow server per test session.

Both start only when a test asks for them (`ray_session`, `mlflow_uri`); the service
fixtures build the FastAPI app on SQLite in a temp folder.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest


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
