"""The submit form's defaults: the cheap kind (evaluate) first, and an adapt's expert select
that names what the server uses when no expert is given: the variant's shipped General
Expert (server/planning.py `_expert_source`), none for an unguided variant (real browser,
real API)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from cenav import vocabulary as vocab

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def url(chromium_path, idle_api, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The API and dashboard without a dispatcher (jobs stay queued)."""
    with idle_api(tmp_path_factory.mktemp("form-defaults")) as api:
        yield api.url


def _default_expert(page) -> tuple[str, str]:
    """The value and label of the expert select's first option (the default)."""
    value, label = page.eval_on_selector("#f-expert option", "o => [o.value, o.textContent]")
    return value, label


def test_the_form_opens_on_evaluate(url: str, page) -> None:
    page.goto(f"{url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    assert page.input_value("#f-kind") == "evaluate"
    assert page.locator("#f-policy").count() == 1  # the evaluate fields are shown
    assert page.console_log.errors == []


def test_the_default_expert_names_the_shipped_expert_of_the_variant(url: str, page) -> None:
    page.goto(f"{url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    page.select_option("#f-kind", "adapt")
    assert page.input_value("#f-variant") == "cenav"
    for variant, kind in vocab.VARIANT_EXPERT.items():
        page.select_option("#f-variant", variant)
        value, label = _default_expert(page)
        assert value == ""  # the spec carries no expert: the server chooses
        assert "train one first" not in label
        if kind is None:
            assert label == f"none ({variant} is unguided)", label
        else:
            assert label == f"default: ge-{kind} (shipped)", label
    page.select_option("#f-variant", "cenav")
    page.select_option("#f-kind", "evaluate")  # a re-render keeps the label right
    page.select_option("#f-kind", "adapt")
    assert _default_expert(page)[1] == "default: ge-velflow (shipped)"
    # what the label promises: an adapt without an expert is queued guided by ge-velflow
    page.select_option("#f-robot", "go2")
    page.click("#submit-btn")
    page.wait_for_selector(".form-status:has-text('submitted adapt job')")
    job_id = page.inner_text(".form-status").split()[-1]
    job = httpx.get(f"{url}/api/jobs/{job_id}", timeout=30).json()
    assert job["spec"].get("expert") is None
    assert page.console_log.errors == []


@pytest.mark.parametrize(("experts", "label"), [
    ([], "default: a regression pretrain, queued first"),
    ([{"id": "e-new", "kind": "regression"}, {"id": "e-old", "kind": "regression"}],
     "default: e-new (the newest regression expert)"),
])
def test_without_a_shipped_expert_the_default_names_the_newest_or_a_pretrain(
    url: str, page, experts: list[dict], label: str
) -> None:
    page.route("**/api/experts", lambda route: route.fulfill(json={"items": experts}))
    page.goto(f"{url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    page.select_option("#f-kind", "adapt")
    page.select_option("#f-variant", "regr-rl")
    assert _default_expert(page) == ("", label)
    assert page.console_log.errors == []


def test_an_adapt_sets_its_validation_curve_in_the_form(url: str, page) -> None:
    """The validation suite (or none) and period reach the spec; a bad period is refused
    beside its field, before any request."""
    page.goto(f"{url}/#/jobs")
    page.wait_for_selector("#f-kind option", state="attached")
    page.select_option("#f-kind", "adapt")
    page.select_option("#f-robot", "go2")
    assert page.input_value("#f-validation_suite") == "quick" and page.input_value("#f-validation_every") == "50"
    page.fill("#f-validation_every", "-1")
    page.click("#submit-btn")
    page.wait_for_selector("#err-validation_every:has-text('validation_every must be an integer in 0..1000000')")
    page.select_option("#f-validation_suite", "")  # none
    page.fill("#f-validation_every", "10")
    page.click("#submit-btn")
    page.wait_for_selector(".form-status:has-text('submitted adapt job')")
    job_id = page.inner_text(".form-status").split()[-1]
    spec = httpx.get(f"{url}/api/jobs/{job_id}", timeout=30).json()["spec"]
    assert spec["validation_suite"] is None and spec["validation_every"] == 10, spec
    assert page.console_log.errors == []
