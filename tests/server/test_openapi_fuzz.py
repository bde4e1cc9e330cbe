"""Schemathesis against the in-process app (SSE excluded): no 5xx on generated input."""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings

from server.app import create_app
from server.settings import Settings

_tmp = Path(tempfile.mkdtemp(prefix="cenav-fuzz-"))
app = create_app(Settings(data_dir=_tmp / "data", dispatch=False, api_token=None,
                          mlflow_uri="http://127.0.0.1:9"))
_client = TestClient(app)
_client.__enter__()  # run the lifespan once: migrations, store, planner (no dispatcher)

schema = schemathesis.openapi.from_asgi("/openapi.json", app).exclude(path_regex=r".*/events$")


@schema.parametrize()
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
def test_api_never_answers_5xx_to_generated_requests(case: schemathesis.Case) -> None:
    response = case.call()
    assert response.status_code < 500, f"{case.method} {case.formatted_path}: {response.status_code} {response.text[:300]}"
