"""The results page shows, under each live table, the same table built from the results
files of the service's `results_dir` (GET /api/results/files)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from cenav.results.record import LevelResult, MachineInfo, ResultRecord, RunConfig, SuiteInfo


def _record(job_id: str, seed: int, sr: float) -> ResultRecord:
    levels = tuple(LevelResult(n, 100, sr, sr / 2) for n in (100, 300, 500, 700))
    return ResultRecord(
        method="cenav", job_id=job_id, adapt_job_id=f"a{seed}", experiment_id=None,
        config=RunConfig("go2", f"a{seed}", "cenav", seed, 30.0, 20, 1024, 1), suite=SuiteInfo("paper", 2, "a" * 64),
        levels=levels, msr=sr, mspl=sr / 2, ett_s=1800.0, time_to_90_s=None, curve=(), expert=None,
        git_commit="abc", machine=MachineInfo(2, "2.13.0", "cpu", 1), spec={"evaluate": {}},
        exported_at="2026-12-15T17:00:00Z")


@pytest.fixture
def files_server(chromium_path: Path, idle_api, tmp_path: Path) -> Iterator[str]:
    """The API without a dispatcher whose results_dir holds two cenav seeds."""
    folder = tmp_path / "results"
    _record("e0", 0, 0.5).save(folder / "e0.json")
    _record("e1", 1, 0.3).save(folder / "e1.json")
    with idle_api(tmp_path / "data", results_dir=folder) as api:
        yield api.url


def test_the_results_page_shows_the_tables_of_the_results_files(files_server: str, page) -> None:
    page.goto(f"{files_server}/#/results")
    page.wait_for_selector("table.results-files[data-table='main'] tbody tr")
    texts = page.locator("table.results-files[data-table='main'] tbody tr").all_inner_texts()
    rows = {t.split("\t")[0].strip(): t for t in texts}
    assert "0.400 ± 0.141 (n=2)" in rows["Ours"] and "paper 0.8575" in rows["Ours"]  # as the CLI prints it
    headers = page.locator("table.results-files[data-table='main'] thead th").all_inner_texts()
    assert headers == ["method", "n", "mSR", "mSPL", "ETT"], headers  # the CLI's names, not the JSON keys
    ablation = page.locator("table.results-files[data-table='ablation'] thead th").all_inner_texts()
    assert ablation[2:4] == ["SR 100", "SPL 100"], ablation
    assert "not measured" in rows["BC"] and "paper 0.0275" in rows["BC"]
    assert "N/A" in rows["DWA"]  # no ETT without training
    assert page.inner_text("table.results[data-table='main']")  # the live table is still there, first
    assert page.console_log.errors == []
