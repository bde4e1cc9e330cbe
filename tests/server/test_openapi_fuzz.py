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

import tempfile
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


def _start_live_api() -> tuple[str, object, threading.Thread, object]:
    """The API under uvicorn on 127.0.0.1 (no dispatcher) with a viser viewer, its data in a
    temp folder."""
    import uvicorn

    from cenav.viz.viewer import start_viewer

    port = _free_port()
    data = Path(tempfile.mkdtemp(prefix="cenav-fuzz-")) / "data"
    settings = Settings(data_dir=data, dispatch=False, api_token=_TOKEN, port=port,
                        mlflow_uri="http://127.0.0.1:9", viewer_port=_free_port())
    viewer = start_viewer(port=settings.viewer_port, runs_root=settings.jobs_dir)
    app = create_app(settings, viewer=viewer)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, name="uvicorn-fuzz", daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the API did not start")
        time.sleep(0.05)
    return f"http://127.0.0.1:{port}", server, thread, viewer


# started at collection: schemathesis needs the document to generate the test cases
LIVE_URL, _server, _thread, _viewer = _start_live_api()
schema = schemathesis.openapi.from_url(f"{LIVE_URL}/openapi.json").exclude(path_regex=r".*/events$")


@pytest.fixture(scope="module", autouse=True)
def _stop_the_live_api() -> Iterator[None]:
    yield
    _server.should_exit = True  # type: ignore[attr-defined]
    _thread.join(timeout=20)
    _viewer.stop()  # type: ignore[attr-defined]


def _all_checks() -> list:  # type: ignore[type-arg]
    from schemathesis.checks import CHECKS, load_all_checks

    load_all_checks()
    return list(CHECKS.get_all())


@pytest.mark.timeout(_TIMEOUT_S)
@schema.parametrize()
@settings(max_examples=_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_the_api_passes_every_schemathesis_check(case: schemathesis.Case) -> None:
    from schemathesis.checks import positive_data_acceptance

    checks = _all_checks()
    if (case.method, case.path) == ("POST", "/api/jobs"):
        # a schema-valid spec may still name a robot, expert or policy that does not exist
        # (or give both budgets): that is a 422 naming the field, by design (docs/API.md)
        checks.remove(positive_data_acceptance)
    case.call_and_validate(checks=checks, headers={"Authorization": f"Bearer {_TOKEN}"})


def test_the_fuzzed_api_is_still_up() -> None:
    assert httpx.get(f"{LIVE_URL}/api/health", timeout=10).status_code == 200
