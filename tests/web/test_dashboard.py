"""The dashboard in a real browser against the real API (Ray + MLflow behind it)."""

from __future__ import annotations

import threading
import time
import uuid

import httpx
import pytest

pytestmark = pytest.mark.browser


def test_an_evaluate_job_submitted_from_the_form_goes_to_succeeded(live_server, page, screenshots) -> None:
    page.goto(f"{live_server.url}/#/jobs")
    page.wait_for_selector("#jobs-table")
    page.select_option("#f-kind", "evaluate")
    page.fill("#f-policy", "dwa")
    page.select_option("#f-suite", "smoke")
    page.click("#submit-btn")
    page.wait_for_selector(".form-status:has-text('submitted evaluate job')")
    job_id = page.inner_text(".form-status").split()[-1]
    row = page.locator(f"#jobs-table tr[data-id='{job_id}']")
    row.wait_for()
    # the row follows the SSE stream: no reload between queued and succeeded
    row.locator(".state-succeeded").wait_for(timeout=150_000)
    assert page.evaluate("performance.getEntriesByType('navigation').length") == 1
    page.screenshot(path=str(screenshots / "jobs.png"), full_page=True)

    row.locator("a").first.click()
    page.wait_for_selector("#job-spec")
    assert '"suite": "smoke"' in page.inner_text("#job-spec")
    page.wait_for_selector("#job-history .state-succeeded")
    page.wait_for_selector("#job-charts figure, #job-charts p")
    assert page.console_log.errors == []


@pytest.mark.slow
def test_a_pretrain_job_page_draws_its_loss_curve(live_server, page, screenshots) -> None:
    job = httpx.post(f"{live_server.url}/api/jobs", timeout=30,
                     json={"kind": "pretrain", "spec": {"preset": "tiny", "expert": "velflow", "seed": 0}})
    assert job.status_code == 201, job.text
    job_id = job.json()["id"]
    deadline = time.time() + 240
    while (state := httpx.get(f"{live_server.url}/api/jobs/{job_id}", timeout=10).json()["state"]) in ("queued", "running"):
        assert time.time() < deadline, "the tiny pretrain did not finish in 240 s"
        time.sleep(1)
    assert state == "succeeded", httpx.get(f"{live_server.url}/api/jobs/{job_id}", timeout=10).json()["error"]
    page.goto(f"{live_server.url}/#/jobs/{job_id}")
    page.wait_for_selector("#job-history .state-succeeded")
    page.wait_for_selector("#job-charts figure svg polyline.series", state="attached")
    points = page.evaluate(
        "Math.max(...[...document.querySelectorAll('#job-charts polyline.series')]"
        ".map(p => p.getAttribute('points').trim().split(/\\s+/).length))")
    assert points >= 10, f"the longest metric curve has {points} points"
    page.wait_for_timeout(300)
    page.screenshot(path=str(screenshots / "job.png"), full_page=True)
    assert page.console_log.errors == []


def test_a_bad_budget_is_shown_next_to_its_field_and_never_sent(live_server, page) -> None:
    posts: list[str] = []
    page.on("request", lambda r: posts.append(r.url) if r.method == "POST" else None)
    page.goto(f"{live_server.url}/#/jobs")
    page.wait_for_selector("#submit-form")
    page.select_option("#f-kind", "adapt")
    page.select_option("#f-robot", "spot")
    page.fill("#f-minutes", "0")
    page.click("#submit-btn")
    assert "minutes must be a number > 0" in page.inner_text("#err-minutes")
    assert page.get_attribute("#f-minutes", "aria-invalid") == "true"
    page.fill("#f-minutes", "5")
    page.fill("#f-iterations", "100")
    page.click("#submit-btn")
    assert "exactly one of minutes or iterations" in page.inner_text("#err-iterations")
    assert page.inner_text("#err-minutes") == ""
    page.fill("#f-iterations", "")
    page.fill("#f-threads", "0")
    page.click("#submit-btn")
    assert "threads must be an integer in 1..256" in page.inner_text("#err-threads")
    assert posts == []
    assert page.console_log.errors == []


def test_the_results_page_renders_the_papers_tables(live_server, page, screenshots) -> None:
    page.goto(f"{live_server.url}/#/results")
    for table in ("ablation", "main", "cross"):
        page.wait_for_selector(f"table.results[data-table='{table}'] tbody tr")
    main = page.inner_text("table.results[data-table='main']")
    assert "DWA" in main and "paper 0.64" in main
    page.screenshot(path=str(screenshots / "results.png"), full_page=True)
    page.goto(f"{live_server.url}/#/robots")
    page.wait_for_selector("#robots-table tbody tr")
    assert "spot" in page.inner_text("#robots-table")
    assert page.console_log.errors == []


def test_a_server_error_shows_a_message_not_a_blank_page(live_server, page) -> None:
    page.goto(f"{live_server.url}/#/jobs/no-such-job")  # a 404: the page says so (no banner needed)
    page.wait_for_selector("#job-not-found")
    assert "job no-such-job not found" in page.inner_text("main")
    page.route("**/api/jobs/j-broken", lambda route: route.fulfill(status=500, json={"detail": "boom"}))
    page.evaluate("location.hash = '#/jobs/j-broken'")  # any other error: a banner and a page
    page.wait_for_selector("#banner:not([hidden])")
    assert "500: boom" in page.inner_text("#banner-text")
    assert "could not be loaded" in page.inner_text("main")


def _start_idle(tmp_path_factory):
    import socket

    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    settings = Settings(data_dir=tmp_path_factory.mktemp("idle"), dispatch=False, api_token=None,
                        mlflow_uri="http://127.0.0.1:9", port=port)
    server = uvicorn.Server(uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    return server, thread, f"http://127.0.0.1:{port}"


@pytest.mark.serial  # a wall-clock bound: run alone, not beside the other xdist worker
def test_first_paint_with_500_jobs_is_under_a_second(chromium_path, browser, tmp_path_factory) -> None:
    server, thread, url = _start_idle(tmp_path_factory)
    try:
        with httpx.Client(base_url=url, timeout=30) as client:
            for i in range(500):
                spec = {"robot": "go2", "policy": "dwa", "suite": "smoke", "seed": i}
                r = client.post("/api/jobs", json={"kind": "evaluate", "spec": spec},
                                headers={"Idempotency-Key": str(uuid.uuid4())})
                assert r.status_code == 201
        context = browser.new_context(viewport={"width": 1280, "height": 860})
        page = context.new_page()
        page.goto(f"{url}/#/jobs")  # warm the HTTP cache of the static files once
        page.wait_for_selector("#jobs-table tbody tr")
        t0 = time.perf_counter()
        page.goto(f"{url}/#/jobs?second")
        page.reload()
        page.wait_for_selector("#jobs-table tbody tr:nth-child(50)")
        elapsed = time.perf_counter() - t0
        assert page.locator("#jobs-table tbody tr").count() == 50
        assert "of 500" in page.inner_text("#jobs-total")
        paint_ms = page.evaluate("performance.now()")
        context.close()
        assert elapsed < 1.0, f"first paint took {elapsed:.2f} s (page clock {paint_ms:.0f} ms)"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
