"""The dashboard's submit form trains Table 2's baselines: a baseline needs a robot
(checked in the page), the job is queued with the baseline's architecture, and an
evaluation of policy "bc" then waits for it (real browser, real API)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from cenav import vocabulary as vocab

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def url(chromium_path, idle_api, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The API and dashboard without a dispatcher (jobs stay queued)."""
    with idle_api(tmp_path_factory.mktemp("pretrain-form")) as api:
        yield api.url


def test_a_baseline_pretrain_is_submitted_from_the_form_and_an_evaluation_waits_for_it(
    url: str, page, tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))  # the API in this process: none installed
    page.goto(f"{url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    page.select_option("#f-kind", "pretrain")
    options = page.eval_on_selector_all("#f-baseline option", "els => els.map(e => e.value)")
    assert options == ["", *vocab.BASELINE_POLICIES]
    assert page.input_value("#f-robot") == "ideal"
    page.select_option("#f-baseline", "dp")
    page.click("#submit-btn")  # the ideal agent has no baseline: refused in the page
    page.wait_for_selector("#err-robot:has-text('choose a robot')")
    assert httpx.get(f"{url}/api/jobs").json()["total"] == 0
    page.select_option("#f-robot", "spot")
    page.select_option("#f-preset", "tiny")
    page.click("#submit-btn")
    page.wait_for_selector(".form-status:has-text('submitted pretrain job')")
    (job,) = httpx.get(f"{url}/api/jobs", params={"kind": "pretrain"}).json()["items"]
    assert {k: job["spec"][k] for k in ("baseline", "robot", "expert", "preset")} == {
        "baseline": "dp", "robot": "spot", "expert": "diffusion", "preset": "tiny"}
    resp = httpx.post(f"{url}/api/jobs", json={"kind": "evaluate", "spec": {"robot": "spot", "policy": "dp"}})
    assert resp.status_code == 201, resp.text
    assert resp.json()["depends_on"] == [job["id"]]
    assert page.console_log.errors == []
