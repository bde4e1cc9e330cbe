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


def test_a_dagger_round_is_submitted_from_the_form_with_its_driver_init_steps_lr_and_weighting(url: str, page) -> None:
    page.goto(f"{url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    page.select_option("#f-kind", "pretrain")
    drivers = page.eval_on_selector_all("#f-driver option", "els => els.map(e => e.value)")
    assert drivers[0] == "" and {"ge-velflow", "ge-velflow-dagger"} <= set(drivers)
    page.select_option("#f-preset", "tiny")
    page.select_option("#f-driver", "ge-velflow")
    page.select_option("#f-init", "ge-velflow")
    page.fill("#f-steps", "0")
    page.click("#submit-btn")  # refused in the page
    page.wait_for_selector("#err-steps:has-text('steps must be an integer')")
    page.fill("#f-steps", "20")
    page.fill("#f-lr", "1e-4")
    page.fill("#f-lr_final", "1.5")
    page.click("#submit-btn")  # refused in the page
    page.wait_for_selector("#err-lr_final:has-text('(0, 1]')")
    page.fill("#f-lr_final", "1")
    weightings = page.eval_on_selector_all("#f-weighting option", "els => els.map(e => e.value)")
    assert weightings == ["", *vocab.WEIGHTINGS]
    page.select_option("#f-weighting", "states")
    page.select_option("#f-baseline", "bc")
    page.select_option("#f-robot", "go2")
    page.click("#submit-btn")  # a baseline takes no driver: refused in the page
    page.wait_for_selector("#err-driver:has-text('no driver')")
    page.select_option("#f-baseline", "")
    page.select_option("#f-robot", "ideal")
    page.select_option("#f-init", "ge-regression")
    page.click("#submit-btn")  # the API refuses an init of another kind, on its field
    page.wait_for_selector("#err-init:has-text('regression expert')")
    page.select_option("#f-init", "ge-velflow")
    page.fill("#f-threads", "0")
    page.click("#submit-btn")  # refused in the page
    page.wait_for_selector("#err-threads:has-text('1..256')")
    page.fill("#f-threads", "2")
    page.click("#submit-btn")
    page.wait_for_selector(".form-status:has-text('submitted pretrain job')")
    jobs = httpx.get(f"{url}/api/jobs", params={"kind": "pretrain"}).json()["items"]
    spec = next(j["spec"] for j in jobs if j["spec"].get("driver"))
    assert {k: spec[k] for k in ("driver", "init", "steps", "lr", "lr_final", "weighting", "preset", "threads")} == {
        "driver": "ge-velflow", "init": "ge-velflow", "steps": 20, "lr": 1e-4, "lr_final": 1.0,
        "weighting": "states", "preset": "tiny", "threads": 2}
    (error,) = page.console_log.errors  # only the API's refusal of the regression init, logged by the browser
    assert "422" in error
