"""Schemathesis over the OpenAPI document of a live API (uvicorn on a loopback port), with
every check schemathesis has: no 5xx, responses match the schema (status codes, content
types, headers, bodies), bad input is refused and good input accepted.

Bounded: `_EXAMPLES` generated requests per operation and `_TIMEOUT_S` per operation. The
viewer runs (viser); the dispatcher is off (jobs are recorded, not run: generated specs would
start hours of training) and MLflow is not reachable (`/metrics` of a job without a run is
empty). The SSE streams are left out (they never end by design). The token is set and
declared (bearer), so the auth check (`ignored_auth`: a POST without it must be a 401) runs.
One check is off for one operation: `positive_data_acceptance` on `POST /api/jobs`, whose
schema-valid specs may name robots, experts or policies that do not exist (a 422 naming the
field, by design).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from server.app import create_app
from server.settings import Settings

_EXAMPLES = 10  # generated requests per operation (and phase)
_TIMEOUT_S = 120  # [s] per operation, all phases
_TOKEN = "fuzz-token"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _settings(data: Path, port: int = 0, viewer_port: int = 0) -> Settings:
    return Settings(data_dir=data, dispatch=False, api_token=_TOKEN, port=port,
                    mlflow_uri="http://127.0.0.1:9", viewer_port=viewer_port)


# The document at collection (schemathesis generates the cases from it), from an app that is
# built but not served: building one touches nothing. The served app must publish the same
# document (checked below). Serving starts only in the fixture, in the process that runs
# this file: at collection every test worker imports it.
_DOCUMENT = create_app(_settings(Path("unused"))).openapi()
schema = schemathesis.openapi.from_dict(_DOCUMENT).exclude(path_regex=r".*/events$")


@pytest.fixture(scope="module")
def live_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The API under uvicorn on 127.0.0.1 (no dispatcher) with a viser viewer, its data in a
    pytest temp folder; stopped after the module."""
    import uvicorn

    from cenav.viz.viewer import start_viewer

    settings = _settings(tmp_path_factory.mktemp("fuzz") / "data", _free_port(), _free_port())
    viewer = start_viewer(port=settings.viewer_port, runs_root=settings.jobs_dir)
    app = create_app(settings, viewer=viewer)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=settings.port, log_level="warning"))
    thread = threading.Thread(target=server.run, name="uvicorn-fuzz", daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 60
        while not server.started:
            if time.monotonic() > deadline or not thread.is_alive():
                raise RuntimeError("the API did not start")
            time.sleep(0.05)
        yield f"http://127.0.0.1:{settings.port}"
    finally:
        server.should_exit = True
        thread.join(timeout=20)
        viewer.stop()


def test_the_served_document_is_the_one_the_cases_came_from(live_url: str) -> None:
    assert httpx.get(f"{live_url}/openapi.json", timeout=10).json() == _DOCUMENT


def _all_checks() -> list:  # type: ignore[type-arg]
    from schemathesis.checks import CHECKS, load_all_checks

    load_all_checks()
    return list(CHECKS.get_all())


@pytest.mark.timeout(_TIMEOUT_S)
@schema.parametrize()
@settings(max_examples=_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_the_api_passes_every_schemathesis_check(case: schemathesis.Case, live_url: str) -> None:
    from schemathesis.checks import positive_data_acceptance

    checks = _all_checks()
    if (case.method, case.path) == ("POST", "/api/jobs"):
        # a schema-valid spec may still name a robot, expert or policy that does not exist
        # (or give both budgets): that is a 422 naming the field, by design (docs/API.md)
        checks.remove(positive_data_acceptance)
    case.call_and_validate(base_url=live_url, checks=checks, headers={"Authorization": f"Bearer {_TOKEN}"})


def test_the_fuzzed_api_is_still_up(live_url: str) -> None:
    assert httpx.get(f"{live_url}/api/health", timeout=10).status_code == 200
