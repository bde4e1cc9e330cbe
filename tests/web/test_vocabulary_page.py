"""The dashboard takes its names from GET /api/vocabulary, and its results tables show each
title once and a failed cell differently from a pending one (real browser, real API)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import httpx
import pytest

from cenav import vocabulary as vocab

pytestmark = pytest.mark.browser


@dataclass(frozen=True)
class Idle:
    url: str
    db_url: str


@pytest.fixture(scope="module")
def idle(chromium_path, idle_api, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Idle]:
    """The API and dashboard without a dispatcher (jobs stay queued) on a free loopback port."""
    with idle_api(tmp_path_factory.mktemp("vocab")) as api:
        yield Idle(api.url, api.db_url)


def _options(page, selector: str) -> list[str]:
    return page.eval_on_selector_all(f"{selector} option", "els => els.map(e => e.value)")


def test_the_submit_form_offers_the_vocabulary(idle: Idle, page) -> None:
    page.goto(f"{idle.url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    assert _options(page, "#f-kind") == list(vocab.JOB_KINDS)
    assert _options(page, "#filter-state")[1:] == list(vocab.JOB_STATES)
    page.select_option("#f-kind", "adapt")
    assert _options(page, "#f-variant") == list(vocab.VARIANTS)
    page.select_option("#f-kind", "evaluate")
    assert _options(page, "#f-suite") == list(vocab.SUITES)
    assert _options(page, "#policy-options") == [*vocab.POLICIES, *vocab.VARIANTS]  # diffusion included
    page.select_option("#f-kind", "pretrain")
    assert _options(page, "#f-preset") == list(vocab.PRESETS)
    assert _options(page, "#f-expert_kind") == list(vocab.EXPERT_KINDS)
    # validateSpec itself: a variant and the diffusion expert are valid policies
    checks = page.evaluate("""async () => {
        const { validateSpec } = await import("/js/validate.js");
        const vocab = await (await fetch("/api/vocabulary")).json();
        const ev = (policy) => validateSpec("evaluate", { robot: "go2", policy, suite: "smoke" },
                                            { robots: ["go2"], vocab }).errors;
        return { diffusion: ev("diffusion"), variant: ev("lambda-0.5"), bad: ev("a b"),
                 unloaded: validateSpec("evaluate", {}, {}).errors };
    }""")
    assert checks["diffusion"] == {} and checks["variant"] == {}
    assert "policy" in checks["bad"] and "vocabulary" in checks["unloaded"]["kind"]
    assert page.console_log.errors == []


def test_results_show_each_title_once_and_failed_cells_unlike_pending(idle: Idle, page) -> None:
    from server.db.store import Store

    resp = httpx.post(f"{idle.url}/api/jobs", json={"kind": "experiment", "spec": {"table": "main", "minutes": 1}})
    assert resp.status_code == 201, resp.text
    table = httpx.get(f"{idle.url}/api/results", params={"table": "main"}).json()
    dwa = next(r for r in table["rows"] if r["method"] == "DWA")["cells"]["msr"]["job_id"]
    Store(idle.db_url).finish(dwa, "failed", error="worker lost")

    page.goto(f"{idle.url}/#/results")
    for name in vocab.TABLES:
        page.wait_for_selector(f"table.results[data-table='{name}'] tbody tr")
    section = page.inner_text("#results-main")
    assert section.count("Table 2 — main comparison (Go2)") == 1
    failed = page.get_attribute("table.results[data-table='main'] tbody tr:nth-child(1) td:nth-of-type(1)", "data-status")
    pending = page.get_attribute("table.results[data-table='main'] tbody tr:nth-child(5) td:nth-of-type(1)", "data-status")
    assert (failed, pending) == ("failed", "pending")
    main = page.inner_text("table.results[data-table='main']")
    assert "failed" in main and "pending" in main
    assert page.console_log.errors == []
