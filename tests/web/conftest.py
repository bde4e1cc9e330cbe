"""Browser-test fixtures: the real API (uvicorn in a thread, real Ray + MLflow from
tests/conftest.py) on a free loopback port, and Debian's headless Chromium via Playwright."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
]
SCREENSHOTS = Path(__file__).resolve().parents[2] / "docs" / "screenshots"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class LiveServer:
    """A running API + dashboard."""

    url: str
    settings: object
    viewer_port: int
    thread: threading.Thread = field(repr=False)


@pytest.fixture(scope="session")
def chromium_path() -> Path:
    if not CHROMIUM.exists():
        pytest.skip("browser tests need Debian's Chromium at /usr/bin/chromium (apt-get install -y chromium)")
    pytest.importorskip("playwright.sync_api")
    return CHROMIUM


@pytest.fixture(scope="session")
def live_server(chromium_path: Path, ray_session: None, mlflow_uri: str,
                tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The real app (dispatcher on, jobs run on Ray, metrics in MLflow) under uvicorn."""
    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    port, viewer_port = _free_port(), _free_port()
    settings = Settings(data_dir=tmp_path_factory.mktemp("service"), dispatch=True, api_token=None,
                        mlflow_uri=mlflow_uri, port=port, viewer_port=viewer_port, ray_num_cpus=2)
    server = uvicorn.Server(uvicorn.Config(create_app(settings), host="127.0.0.1", port=port,
                                           log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, name="uvicorn-browser-tests", daemon=True)
    thread.start()
    deadline = time.time() + 60
    while not server.started:
        if time.time() > deadline or not thread.is_alive():
            raise RuntimeError("the API did not start")
        time.sleep(0.05)
    yield LiveServer(f"http://127.0.0.1:{port}", settings, viewer_port, thread)
    server.should_exit = True
    thread.join(timeout=20)


@pytest.fixture(scope="session")
def browser(chromium_path: Path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(chromium_path), args=CHROMIUM_ARGS)
        yield b
        b.close()


@dataclass
class ConsoleLog:
    """Console errors and uncaught exceptions of one page."""

    errors: list[str] = field(default_factory=list)


@pytest.fixture
def page(browser):
    """A fresh laptop-sized page that records console errors (`page.console.errors`)."""
    context = browser.new_context(viewport={"width": 1280, "height": 860})
    pg = context.new_page()
    log = ConsoleLog()
    pg.on("console", lambda m: log.errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: log.errors.append(str(e)))
    pg.console_log = log
    pg.set_default_timeout(20_000)
    yield pg
    context.close()


@pytest.fixture(scope="session")
def screenshots(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Where the browser tests save their screenshots: docs/screenshots (the README's
    pictures) when CENAV_UPDATE_SCREENSHOTS=1, else a temporary folder, so that a test run
    leaves the checkout unchanged."""
    if os.environ.get("CENAV_UPDATE_SCREENSHOTS") == "1":
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        return SCREENSHOTS
    return tmp_path_factory.mktemp("screenshots")


def _node_map(module: Path, fn: str, calls: list[list[object]]) -> list[object]:
    import json
    import subprocess

    script = (f"const m = await import({json.dumps(module.as_uri())});"
              f"console.log(JSON.stringify({json.dumps(calls)}.map((a) => m.{fn}(...a))));")
    out = subprocess.run(["node", "--input-type=module", "-e", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="session")
def node_map():  # type: ignore[no-untyped-def]
    """`node_map(module, fn, calls)`: `fn(*args)` of the ES module `module` (a Path) for each
    `args` in `calls`, run by Node; the JSON results in order (the dashboard's pure
    functions). Skips without Node."""
    import shutil

    if shutil.which("node") is None:
        pytest.skip("needs Node.js")
    return _node_map
