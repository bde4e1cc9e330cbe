"""Service fixtures: settings on a temp SQLite database, the in-process app."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings

# Starlette's TestClient sends `Host: testserver`; the loopback names are the default.
TEST_HOSTS = ["127.0.0.1", "localhost", "[::1]", "testserver"]


def make_settings(tmp_path: Path, **overrides: object) -> Settings:
    """Settings isolated in `tmp_path` (no dispatcher unless asked)."""
    values: dict[str, object] = {"data_dir": tmp_path / "data", "dispatch": False, "api_token": None,
                                 "mlflow_uri": "http://127.0.0.1:9", "allowed_hosts": TEST_HOSTS}
    values.update(overrides)
    return Settings(**values)  # type: ignore[arg-type]


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    """The app without a dispatcher (records jobs only), no token."""
    with TestClient(create_app(make_settings(tmp_path))) as c:
        yield c


@pytest.fixture
def token_client(tmp_path: Path) -> Iterator[TestClient]:
    """The app with `CENAV_API_TOKEN=s3cret`."""
    with TestClient(create_app(make_settings(tmp_path, api_token="s3cret"))) as c:
        yield c


@pytest.fixture
def settings_for(tmp_path: Path) -> Callable[..., Settings]:
    """`make_settings` in this test's `tmp_path`: `settings_for(api_token="x")`."""
    return lambda **overrides: make_settings(tmp_path, **overrides)
