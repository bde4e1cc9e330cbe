"""A stack with an API token, in a real browser: the dashboard asks for the token on a 401 and
then submits; "Open in viewer" is a token-checked POST; /docs renders with no network."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = pytest.mark.browser

TOKEN = "dashboard-s3cret"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class TokenStack:
    url: str
    app: Any
    viewer: Any


@pytest.fixture(scope="module")
def token_stack(chromium_path: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[TokenStack]:
    """API + dashboard with CENAV_API_TOKEN set and a real viser viewer (no dispatcher)."""
    import uvicorn

    from cenav.viz.viewer import start_viewer
    from server.app import create_app
    from server.settings import Settings

    port, viewer_port = _free_port(), _free_port()
    settings = Settings(data_dir=tmp_path_factory.mktemp("token"), dispatch=False, api_token=TOKEN,
                        mlflow_uri="http://127.0.0.1:9", port=port, viewer_port=viewer_port)
    viewer = start_viewer(port=viewer_port, runs_root=settings.jobs_dir)
    app = create_app(settings, viewer=viewer)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, name="uvicorn-token-tests", daemon=True)
    thread.start()
    deadline = time.time() + 60
    while not server.started:
        assert time.time() < deadline and thread.is_alive(), "the API did not start"
        time.sleep(0.05)
    yield TokenStack(f"http://127.0.0.1:{port}", app, viewer)
    server.should_exit = True
    thread.join(timeout=20)
    viewer.stop()


def test_a_401_asks_for_the_token_and_the_saved_token_makes_submit_work(token_stack: TokenStack, page) -> None:
    page.goto(f"{token_stack.url}/#/jobs")
    page.wait_for_selector("#submit-form")
    assert page.inner_text("#token-toggle") == "no token"
    page.select_option("#f-kind", "evaluate")
    page.fill("#f-policy", "dwa")
    page.select_option("#f-suite", "smoke")
    page.click("#submit-btn")
    page.wait_for_selector("#token-form:not([hidden])")
    assert "needs an API token" in page.inner_text("#token-hint")
    assert token_stack.app.state.store.list_jobs()[1] == 0

    page.fill("#api-token", TOKEN)
    page.click("#token-save")
    assert page.inner_text("#token-toggle") == "token set"
    assert page.evaluate("localStorage.getItem('cenav-token')") == TOKEN
    sent: list[str | None] = []
    page.on("request", lambda r: sent.append(r.headers.get("authorization")) if r.method == "POST" else None)
    page.click("#submit-btn")
    page.wait_for_selector(".form-status:has-text('submitted evaluate job')")
    assert sent == [f"Bearer {TOKEN}"]
    assert token_stack.app.state.store.list_jobs()[1] == 1
    page.reload()  # the token survives a reload (localStorage)
    page.wait_for_selector("#token-toggle.on")
    page.console_log.errors[:] = [e for e in page.console_log.errors if "401" not in e]
    assert page.console_log.errors == []


def test_open_in_viewer_posts_with_the_token_and_opens_the_viewer_on_that_run(token_stack: TokenStack, page) -> None:
    from cenav.viz.decision_point import decision_point_world
    from cenav.viz.rollouts import RolloutSet
    from server.db.store import JobDraft

    (job,) = token_stack.app.state.store.create_jobs([JobDraft(kind="evaluate", spec={"robot": "go2"})])
    poses = np.zeros((3, 10, 3), np.float32)
    poses[..., 0] = np.linspace(1.0, 9.0, 10, dtype=np.float32)
    RolloutSet(decision_point_world(), poses, np.full(3, 10), np.ones(3, np.int8), poses[:, -1, :2].copy(),
               np.zeros(3, np.int64), np.zeros(3, np.int64)).save(
        token_stack.app.state.settings.jobs_dir / job.id / "eval")
    page.goto(f"{token_stack.url}/")
    page.evaluate(f"localStorage.setItem('cenav-token', '{TOKEN}')")
    page.goto(f"{token_stack.url}/#/jobs/{job.id}")
    page.wait_for_selector("#viewer-open")
    with page.context.expect_page() as popup_info:
        page.click("#viewer-open")
    popup = popup_info.value
    popup.wait_for_url(f"{token_stack.viewer.url.rstrip('/')}/**", timeout=20_000)
    assert token_stack.viewer._run.value == f"{job.id}/eval"
    popup.close()
    assert page.console_log.errors == []


def test_docs_render_swagger_ui_with_every_outside_request_blocked(token_stack: TokenStack, page) -> None:
    outside: list[str] = []

    def only_loopback(route) -> None:  # type: ignore[no-untyped-def]
        if route.request.url.startswith(token_stack.url):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    page.route("**/*", only_loopback)
    page.goto(f"{token_stack.url}/docs")
    page.wait_for_selector(".swagger-ui .info .title", timeout=20_000)
    assert "CE-Nav service" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock-summary-path[data-path='/api/robots']", state="attached")
    assert outside == []
