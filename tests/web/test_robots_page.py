"""The dashboard's Robots page adds a robot with (min, max) limits from its form or from a
JSON profile file (real browser, real API)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def api_url(chromium_path, idle_api, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The API and dashboard without a dispatcher on a free loopback port."""
    with idle_api(tmp_path_factory.mktemp("robots-page")) as api:
        yield api.url


def _fill_limits(page, limits: dict[str, tuple[str, str]]) -> None:
    for axis, (lo, hi) in limits.items():
        page.fill(f"#r-{axis}-min", lo)
        page.fill(f"#r-{axis}-max", hi)


def _robots(url: str) -> dict[str, dict]:
    return {r["name"]: r for r in httpx.get(f"{url}/api/robots", timeout=30).json()["items"]}


def test_the_form_adds_a_differential_drive_robot_that_the_job_form_then_offers(api_url: str, page) -> None:
    page.goto(f"{api_url}/#/robots")
    page.wait_for_selector("#robots-table tbody tr[data-name='go2']")
    assert page.inner_text("#robots-table tr[data-name='go2'] td[data-axis='vx']") == "±1.5"
    page.fill("#r-name", "diffweb")
    page.fill("#r-radius", "0.3")
    _fill_limits(page, {"vx": ("-0.5", "1.0"), "vy": ("0", "0"), "vyaw": ("-1", "1")})
    page.click("#robot-submit")
    page.wait_for_selector("#robot-status:has-text('added robot diffweb')")
    row = "#robots-table tr[data-name='diffweb']"
    page.wait_for_selector(row)
    cells = [page.inner_text(f"{row} td[data-axis='{a}']") for a in ("vx", "vy", "vyaw")]
    assert cells == ["-0.5 … 1", "0", "±1"]
    assert _robots(api_url)["diffweb"]["limits"] == {"vx": [-0.5, 1.0], "vy": 0.0, "vyaw": 1.0}
    # the submit form of the jobs page now offers it
    page.goto(f"{api_url}/#/jobs")
    page.wait_for_selector("#submit-form")
    page.select_option("#f-kind", "adapt")
    options = page.eval_on_selector_all("#f-robot option", "els => els.map(e => e.value)")
    assert "diffweb" in options
    assert page.console_log.errors == []


def test_a_range_without_zero_is_shown_at_its_axis_and_never_sent(api_url: str, page) -> None:
    posts: list[str] = []
    page.on("request", lambda r: posts.append(r.url) if r.method == "POST" else None)
    page.goto(f"{api_url}/#/robots")
    page.wait_for_selector("#robot-form")
    page.fill("#r-name", "Bad Name")
    _fill_limits(page, {"vx": ("0.2", "1.0"), "vy": ("0", "0"), "vyaw": ("-1", "1")})
    page.click("#robot-submit")
    assert "min <= 0 <= max" in page.inner_text("#rerr-vx")
    assert page.get_attribute("#r-vx-min", "aria-invalid") == "true"
    assert "a-z, 0-9" in page.inner_text("#rerr-name")
    assert page.inner_text("#rerr-vy") == ""
    assert posts == []
    assert page.console_log.errors == []


def test_a_json_profile_file_fills_the_form_and_keeps_its_controller(api_url: str, page, tmp_path: Path) -> None:
    doc = {"name": "wheely", "radius": 0.35, "limits": {"vx": [-0.3, 0.8], "vy": 0, "vyaw": 1.2},
           "controller": {"latency": 0.05, "time_constant": {"vx": 0.2, "vy": 0.2, "vyaw": 0.1}},
           "source": "dashboard test"}
    path = tmp_path / "wheely.json"
    path.write_text(json.dumps(doc))
    page.goto(f"{api_url}/#/robots")
    page.wait_for_selector("#robot-form")
    page.set_input_files("#r-file", str(path))
    page.wait_for_selector("#robot-status:has-text('loaded wheely.json')")
    assert page.input_value("#r-name") == "wheely" and page.input_value("#r-vx-min") == "-0.3"
    assert page.input_value("#r-vyaw-min") == "-1.2" and page.input_value("#r-vy-max") == "0"
    page.click("#robot-submit")
    page.wait_for_selector("#robot-status:has-text('added robot wheely')")
    assert _robots(api_url)["wheely"]["limits"] == {"vx": [-0.3, 0.8], "vy": 0.0, "vyaw": 1.2}
    # a value the server refuses (a physical range of ranges.py) is shown, not swallowed
    bad = tmp_path / "slow.json"
    bad.write_text(json.dumps(doc | {"name": "slow", "controller": {"substeps": 2000}}))
    page.set_input_files("#r-file", str(bad))
    page.wait_for_selector("#robot-status:has-text('loaded slow.json')")
    page.click("#robot-submit")
    page.wait_for_selector("#robot-status:has-text('refused by the server')")
    assert "substeps" in page.inner_text("#robot-status")
    assert "slow" not in _robots(api_url)
    # a built-in name is a 409: the sentence names the reason, without the status code in it
    builtin = tmp_path / "go2.json"
    builtin.write_text(json.dumps(doc | {"name": "go2"}))
    page.set_input_files("#r-file", str(builtin))
    page.wait_for_selector("#robot-status:has-text('loaded go2.json')")
    page.click("#robot-submit")
    page.wait_for_selector("#robot-status:has-text('refused by the server')")
    assert page.inner_text("#robot-status") == "refused by the server: robot 'go2' is built in"
