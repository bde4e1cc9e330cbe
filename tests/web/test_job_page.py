"""The job page and its banners: a banner belongs to the page that raised it, a missing job
is a "not found" page, a cancel says what happened, degenerate metric series still show,
and short ETTs read in seconds or minutes (real browser, real API without a dispatcher; the
tests move jobs through their states in the API's database)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def idle(chromium_path, idle_api, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """The API and dashboard without a dispatcher (jobs stay queued) on a free loopback port
    (tests/conftest.py `IdleApi`: url, port, db_url)."""
    with idle_api(tmp_path_factory.mktemp("job-page")) as api:
        yield api


def _store(idle: Any):
    from server.db.store import Store

    return Store(idle.db_url)


def _evaluate_job(idle: Any, seed: int = 0) -> str:
    """A queued evaluate job's id."""
    spec = {"robot": "go2", "policy": "dwa", "suite": "smoke", "seed": seed}
    resp = httpx.post(f"{idle.url}/api/jobs", json={"kind": "evaluate", "spec": spec}, timeout=30)
    assert resp.status_code == 201, resp.text
    return resp.json()["id"]


def _errors(page) -> list[str]:
    """Console errors other than the browser's own line for an HTTP error response."""
    return [e for e in page.console_log.errors if "Failed to load resource" not in e]


def _go(page, hash_: str) -> None:
    """Navigate within the page (a hashchange, as a click on a nav link)."""
    page.evaluate("(h) => { location.hash = h; }", hash_)


def test_a_banner_is_cleared_when_the_route_changes(idle: Any, page) -> None:
    page.route("**/api/jobs/j-broken", lambda route: route.fulfill(status=500, json={"detail": "database locked"}))
    page.goto(f"{idle.url}/#/jobs/j-broken")
    page.wait_for_selector("#banner:not([hidden])")
    assert "could not load job j-broken" in page.inner_text("#banner-text")
    for hash_, ready in (("#/results", "table.results"), ("#/robots", "#robots-table"), ("#/jobs", "#jobs-table")):
        _go(page, hash_)
        page.wait_for_selector(ready)
        assert page.is_hidden("#banner"), f"the job page's banner is still shown on {hash_}"
    # ... and a banner raised after the route change is shown
    _go(page, "#/jobs/j-broken")
    page.wait_for_selector("#banner:not([hidden])")
    assert _errors(page) == []


def test_a_missing_job_is_a_not_found_page_without_empty_sections(idle: Any, page) -> None:
    page.goto(f"{idle.url}/#/jobs/j-nope")
    page.wait_for_selector("#job-not-found")
    assert page.inner_text("#job-not-found h1") == "job j-nope not found"
    assert page.get_attribute("#job-not-found a[href='#/jobs']", "href") == "#/jobs"
    for section in ("#job-spec", "#job-history", "#job-log", "#job-charts", "#job-artifacts"):
        assert page.locator(section).count() == 0, f"{section} rendered for a missing job"
    assert page.is_hidden("#banner")  # the page itself says it
    page.click("#job-not-found a[href='#/jobs']")
    page.wait_for_selector("#jobs-table")
    assert _errors(page) == []


def test_a_cancel_banner_says_a_cancel_was_requested_then_the_final_state(idle: Any, page) -> None:
    job_id = _evaluate_job(idle, seed=1)
    store = _store(idle)
    assert store.mark_running(job_id, None)
    page.goto(f"{idle.url}/#/jobs/{job_id}")
    page.wait_for_selector(".job-header .state-running")
    page.click(".job-header button[data-action='cancel']")
    page.wait_for_selector("#banner:not([hidden])")
    text = page.inner_text("#banner-text")
    assert text.startswith(f"cancel requested for {job_id}") and "running" not in text, text
    assert store.finish(job_id, "cancelled", message="cancelled")  # what the worker does next
    page.wait_for_selector(".job-header .state-cancelled")
    page.wait_for_function(
        "() => document.getElementById('banner').hidden || !/requested/.test(document.getElementById('banner-text').textContent)")
    if page.is_visible("#banner"):
        assert page.inner_text("#banner-text") == f"{job_id} cancelled"
    assert _errors(page) == []


def test_cancelling_a_queued_job_from_the_list_says_it_is_cancelled(idle: Any, page) -> None:
    job_id = _evaluate_job(idle, seed=2)
    page.goto(f"{idle.url}/#/jobs")
    row = page.locator(f"#jobs-table tr[data-id='{job_id}']")
    row.locator("button[data-action='cancel']").click()
    row.locator(".state-cancelled").wait_for()
    assert page.inner_text("#banner-text") == f"{job_id} cancelled"
    assert _errors(page) == []


def test_a_second_click_on_retry_says_the_job_is_already_being_retried(idle: Any, page) -> None:
    job_id = _evaluate_job(idle, seed=3)
    httpx.post(f"{idle.url}/api/jobs/{job_id}/cancel", timeout=30)
    page.goto(f"{idle.url}/#/jobs")
    button = page.locator(f"#jobs-table tr[data-id='{job_id}'] button[data-action='retry']")
    button.click()
    page.wait_for_function("() => document.querySelector('#banner-text').textContent.includes('new job')")
    retry = page.inner_text("#banner-text").rsplit(" ", 1)[-1]
    button.click()
    page.wait_for_function("() => document.querySelector('#banner-text').textContent.includes('already')")
    assert page.inner_text("#banner-text").startswith(
        f"retry failed: 409: job '{job_id}' is already being retried as '{retry}' (queued)")
    listed = httpx.get(f"{idle.url}/api/jobs", timeout=30).json()["items"]
    assert [j["id"] for j in listed if j.get("retry_of") == job_id] == [retry]


def test_the_state_history_shows_a_suspension_and_the_resume(idle: Any, page) -> None:
    job_id = _evaluate_job(idle, seed=4)
    store = _store(idle)
    store.mark_dispatched(job_id, "actor-1")
    store.mark_running(job_id, None)
    store.requeue(job_id, "suspended at iteration 29; back in the queue")  # the service stopped
    store.add_event(job_id, "resumed", {"iteration": 29})
    store.mark_dispatched(job_id, "actor-2")
    store.mark_running(job_id, None)
    store.finish(job_id, "succeeded")
    store.dispose()
    page.goto(f"{idle.url}/#/jobs/{job_id}")
    page.wait_for_selector("#job-history .state-succeeded")
    items = page.locator("#job-history li").all_inner_texts()
    states = [re.split(r"\s", t.strip(), maxsplit=1)[0] for t in items]
    assert states == ["queued", "running", "queued", "resumed", "running", "succeeded"], items
    assert items[2].endswith("— suspended at iteration 29; back in the queue") and items[3].endswith("— at iteration 29")
    assert _errors(page) == []


def _series_geometry(page, group: str) -> dict:
    """The chart of metric group `group`: its plot box, markers, polyline points, y ticks."""
    return page.evaluate("""(group) => {
        const svg = document.querySelector(`figure[data-metric-group="${group}"] svg`);
        const line = svg.querySelector("polyline.series");
        const points = line.getAttribute("points").trim().split(/\\s+/).filter(Boolean).map((p) => p.split(",").map(Number));
        const markers = [...svg.querySelectorAll("circle.marker")].map((c) => [Number(c.getAttribute("cx")), Number(c.getAttribute("cy"))]);
        const ticks = [...svg.querySelectorAll("g.axes text[text-anchor='end']")].map((t) => t.textContent);
        const grid = [...svg.querySelectorAll("line.grid")];
        const ys = grid.map((l) => Number(l.getAttribute("y1")));
        const box = { x0: Number(grid[0].getAttribute("x1")), x1: Number(grid[0].getAttribute("x2")),
                      y0: Math.min(...ys), y1: Math.max(...ys) };
        return { points, markers, ticks, box };
    }""", group)


def _inside(g: dict, x: float, y: float) -> bool:
    """Whether (x, y) lies in the plot: within its width, strictly between its lowest and
    highest y grid lines (a value on neither edge of its y range)."""
    box = g["box"]
    return box["x0"] <= x <= box["x1"] and box["y0"] < y < box["y1"]


def test_degenerate_metric_series_are_drawn_with_markers_and_a_y_range(idle: Any, page) -> None:
    job_id = _evaluate_job(idle, seed=3)
    t = 1_700_000_000_000
    metrics = {
        "val/sr": [{"step": 3, "value": 0.0, "timestamp": t}, {"step": 3, "value": 0.0, "timestamp": t}],
        "val/spl": [{"step": 3, "value": 0.25, "timestamp": t}],
        "custom": [{"step": s, "value": 0.5, "timestamp": t + s} for s in (1, 2, 3)],  # flat
    }
    page.route(f"**/api/jobs/{job_id}/metrics", lambda route: route.fulfill(json={"metrics": metrics}))
    page.goto(f"{idle.url}/#/jobs/{job_id}")
    for group in metrics:
        page.wait_for_selector(f"figure[data-metric-group='{group}'] svg")
        g = _series_geometry(page, group)
        assert len(set(g["ticks"])) >= 2, f"{group}: no y range ({g['ticks']})"
        if group == "custom":  # a flat line: drawn across the plot, inside it (not on an edge)
            xs = {x for x, _ in g["points"]}
            ys = {y for _, y in g["points"]}
            assert len(xs) == 3 and len(ys) == 1, g
            assert all(_inside(g, x, y) for x, y in g["points"]), g
        else:  # all points at one x: one marker per distinct point
            assert len(g["markers"]) == 1, f"{group}: no marker drawn ({g})"
            assert _inside(g, *g["markers"][0]), g
    assert _errors(page) == []


def test_a_short_ett_reads_in_seconds_and_a_long_one_in_hours(idle: Any, page) -> None:
    short, long_ = _evaluate_job(idle, seed=4), _evaluate_job(idle, seed=5)
    store = _store(idle)
    for job_id, ett_s in ((short, 14.4), (long_, 5400.0)):
        assert store.mark_running(job_id, None)
        assert store.finish(job_id, "succeeded", ett_s=ett_s)
    page.goto(f"{idle.url}/#/jobs")
    cell = lambda job_id: page.inner_text(f"#jobs-table tr[data-id='{job_id}'] td:nth-child(8)")  # noqa: E731
    page.wait_for_selector(f"#jobs-table tr[data-id='{short}']")
    assert (cell(short), cell(long_)) == ("14.4 s", "1.50 h")
    _go(page, f"#/jobs/{short}")
    page.wait_for_selector(".job-header .state-succeeded")
    assert re.search(r"\bETT 14\.4 s\b", page.inner_text(".job-meta")), page.inner_text(".job-meta")
    assert _errors(page) == []


def test_a_retry_links_the_job_it_retries_and_dependencies_read_as_separate_links(idle: Any, page) -> None:
    first = _evaluate_job(idle, seed=7)
    httpx.post(f"{idle.url}/api/jobs/{first}/cancel", timeout=30)
    retry = httpx.post(f"{idle.url}/api/jobs/{first}/retry", timeout=30).json()["id"]
    page.goto(f"{idle.url}/#/jobs/{retry}")
    page.wait_for_selector("#job-retry-of")
    assert page.inner_text("#job-retry-of") == f"retry of {first}"
    assert page.get_attribute("#job-retry-of a", "href") == f"#/jobs/{first}"
    assert page.locator("#viewer-open").count() == 1  # an evaluation that may still save rollouts
    page.goto(f"{idle.url}/#/jobs/{first}")  # cancelled: no rollouts, so no "Open in viewer"
    page.wait_for_selector(".job-header h1")
    assert page.locator("#viewer-open").count() == 0
    exp = httpx.post(f"{idle.url}/api/jobs", json={"kind": "experiment", "spec": {
        "table": "main", "rows": ["DWA"], "seeds": [0, 1]}}, timeout=30).json()
    page.goto(f"{idle.url}/#/jobs/{exp['id']}")
    page.wait_for_selector(".job-meta a")
    deps = page.locator(".job-meta span", has_text="depends on")
    assert deps.inner_text() == "depends on " + ", ".join(exp["depends_on"])
    assert _errors(page) == []
