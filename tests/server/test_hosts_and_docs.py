"""Only the configured Host names are served (DNS rebinding), and /docs works offline."""

from __future__ import annotations

import re
from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


@pytest.fixture
def loopback_client(settings_for: Callable[..., Settings]) -> TestClient:
    """The app with the default allowed hosts (loopback names only)."""
    settings = settings_for()
    settings.allowed_hosts = Settings.model_fields["allowed_hosts"].default
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8765") as c:
        yield c  # type: ignore[misc]


@pytest.mark.parametrize("host", ["127.0.0.1:8765", "localhost:8765", "[::1]:8765", "LOCALHOST", "127.0.0.1"])
def test_loopback_host_names_are_served(loopback_client: TestClient, host: str) -> None:
    assert loopback_client.get("/api/jobs", headers={"host": host}).status_code == 200


@pytest.mark.parametrize("host", ["evil.example:8765", "attacker.test", "127.0.0.1.nip.io:8765", "10.0.0.5:8765", ""])
def test_any_other_host_header_is_refused_before_any_route_runs(loopback_client: TestClient, host: str) -> None:
    doc = {"name": "rebound", "radius": 0.3, "limits": {"vx": 1.0, "vy": 0.5, "vyaw": 1.0}}
    for method, path, body in (("GET", "/api/jobs", None), ("POST", "/api/robots", doc), ("GET", "/", None)):
        resp = loopback_client.request(method, path, json=body, headers={"host": host})
        assert resp.status_code == 400, (method, path, resp.status_code)
    assert loopback_client.app.state.store.list_robots() == []  # type: ignore[attr-defined]


def test_the_public_host_and_configured_names_are_added(settings_for: Callable[..., Settings]) -> None:
    settings = settings_for(public_host="cenav.lab", allowed_hosts=["127.0.0.1", "::1"])
    assert settings.trusted_hosts == ["127.0.0.1", "[::1]", "cenav.lab"]
    with TestClient(create_app(settings), base_url="http://cenav.lab:8765") as c:
        assert c.get("/api/jobs").status_code == 200
        assert c.get("/api/jobs", headers={"host": "[::1]:8765"}).status_code == 200
        assert c.get("/api/jobs", headers={"host": "localhost"}).status_code == 400


def test_docs_load_swagger_ui_from_the_service_itself(client: TestClient) -> None:
    page = client.get("/docs")
    assert page.status_code == 200
    urls = re.findall(r"""(?:src|href|url)\s*[:=]\s*['"]([^'"]+)['"]""", page.text)
    assert urls, page.text
    assert not [u for u in urls if "://" in u], urls  # nothing from a CDN
    for url in urls:
        got = client.get(url)
        assert got.status_code == 200, url
    assert any(u.endswith("swagger-ui-bundle.js") for u in urls) and any(u.endswith(".css") for u in urls)
    assert client.get("/openapi.json").json()["info"]["title"] == "CE-Nav service"
