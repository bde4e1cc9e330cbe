"""The README's results tables are the output of `cenav-cli results --from results/`.

A README section between `<!-- results:TABLE -->` and `<!-- /results:TABLE -->` (each
marker on its own line; TABLE = ablation, main, cross) must equal, byte for byte, the output
of `cenav-cli results --from results/ --table TABLE --format md`. While results/ holds no
record of an ablation row, the check is skipped and says so.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.results.paper import ROWS
from cenav.results.record import load_records
from cenav.results.tables import select

ROOT = Path(__file__).resolve().parents[2]


def readme_section(text: str, name: str) -> str | None:
    """The text between the lines `<!-- results:NAME -->` and `<!-- /results:NAME -->`
    (the newline after the opening marker excluded), or None without both markers."""
    start, end = f"<!-- results:{name} -->\n", f"<!-- /results:{name} -->"
    i = text.find(start)
    j = text.find(end, i + len(start)) if i >= 0 else -1
    if i < 0 or j < 0:
        return None
    return text[i + len(start):j]


def table_output(results: Path, table: str) -> str:
    """What `cenav-cli results --from RESULTS --table TABLE --format md` prints."""
    out = CliRunner().invoke(_app, ["results", "--from", str(results), "--table", table, "--format", "md"])
    assert out.exit_code == 0, out.output
    return out.output


def has_rows(results: Path, table: str) -> bool:
    """Whether `results` holds a record of any row of `table`."""
    if not results.is_dir():
        return False
    records = load_records(results)
    return any(select(records, r.method, r.robot) for r in ROWS[table])


def check_readme_table(readme: Path, results: Path, table: str) -> None:
    """Fail unless the README section of `table` is the command's output, byte for byte."""
    section = readme_section(readme.read_text(), table)
    assert section is not None, (f"{readme.name} has no <!-- results:{table} --> ... <!-- /results:{table} --> "
                                 "section; paste the output of `cenav-cli results --from results/ --table "
                                 f"{table} --format md` between those markers")
    assert section == table_output(results, table), (
        f"{readme.name}'s {table} table differs from `cenav-cli results --from results/ --table {table} "
        "--format md`; paste the command's output again")


@pytest.mark.skipif(not has_rows(ROOT / "results", "ablation"),
                    reason="results/ holds no results file of an ablation row yet (issue 12 part 2)")
def test_the_readme_ablation_table_is_the_results_command_output() -> None:
    check_readme_table(ROOT / "README.md", ROOT / "results", "ablation")


@pytest.mark.skipif(not has_rows(ROOT / "results", "main"),
                    reason="results/ holds no results file of a main-table row yet (issue 12 part 2)")
def test_the_readme_main_table_is_the_results_command_output() -> None:
    check_readme_table(ROOT / "README.md", ROOT / "results", "main")


@pytest.mark.skipif(not has_rows(ROOT / "results", "cross"),
                    reason="results/ holds no results file of a cross-embodiment row yet (issue 12 part 2)")
def test_the_readme_cross_table_is_the_results_command_output() -> None:
    check_readme_table(ROOT / "README.md", ROOT / "results", "cross")


def test_the_readme_check_finds_a_pasted_table_and_a_stale_one(tmp_path: Path) -> None:
    from cenav.results.record import (
        CurvePoint,
        LevelResult,
        MachineInfo,
        ResultRecord,
        RunConfig,
        SuiteInfo,
    )

    levels = tuple(LevelResult(n, 100, 0.5, 0.4) for n in (100, 300, 500, 700))
    rec = ResultRecord(
        method="cenav", job_id="j1", adapt_job_id="a1", experiment_id=None,
        config=RunConfig("go2", "a1", "cenav", 0, 30.0, 20, 1024, 1), suite=SuiteInfo("paper", 2, "f" * 64),
        levels=levels, msr=0.5, mspl=0.4, ett_s=1800.0, time_to_90_s=900.0,
        curve=(CurvePoint(900.0, 10, 0.5), CurvePoint(1800.0, 20, 0.5)), expert=None, git_commit="abc",
        machine=MachineInfo(2, "2.13.0", "cpu", 1), spec={"evaluate": {}}, exported_at="2026-12-15T17:00:00Z")
    results = tmp_path / "results"
    rec.save(results / "cenav.json")
    assert has_rows(results, "ablation") and not has_rows(tmp_path / "empty", "ablation")
    readme = tmp_path / "README.md"
    table = table_output(results, "ablation")
    readme.write_text(f"# x\n\n<!-- results:ablation -->\n{table}<!-- /results:ablation -->\n\nmore\n")
    check_readme_table(readme, results, "ablation")
    readme.write_text(f"# x\n\n<!-- results:ablation -->\n{table.replace('0.500', '0.501')}<!-- /results:ablation -->\n")
    with pytest.raises(AssertionError, match="differs"):
        check_readme_table(readme, results, "ablation")
    readme.write_text("# x\n")
    with pytest.raises(AssertionError, match="no <!-- results:ablation -->"):
        check_readme_table(readme, results, "ablation")


def _separate_sections() -> list[tuple[str, str]]:
    """(folder, table) of every sub-folder of results/ marked separate (`SEPARATE.md`) and
    every table it was run for (its `<table>/` sub-folder, where an experiment writes, holds
    rows of that table): the README reports each as section `FOLDER/TABLE`."""
    from cenav.results.record import SEPARATE

    found = []
    for marker in sorted((ROOT / "results").glob(f"*/{SEPARATE}")):
        found += [(marker.parent.name, t) for t in ROWS if has_rows(marker.parent / t, t)]
    return found


@pytest.mark.parametrize(("folder", "table"), _separate_sections())
def test_the_readme_table_of_a_separate_measurement_is_its_results_command_output(folder: str, table: str) -> None:
    """`<!-- results:FOLDER/TABLE -->` is `cenav-cli results --from results/FOLDER/ --table TABLE`."""
    readme = ROOT / "README.md"
    name = f"{folder}/{table}"
    section = readme_section(readme.read_text(), name)
    assert section is not None, (f"README.md has no <!-- results:{name} --> section; paste the output of "
                                 f"`cenav-cli results --from results/{folder}/ --table {table} --format md` there")
    assert section == table_output(ROOT / "results" / folder, table), (
        f"README.md's {name} table differs from `cenav-cli results --from results/{folder}/ --table {table} "
        "--format md`; paste the command's output again")


def test_the_readme_claims_are_the_claims_command_output() -> None:
    """`<!-- results:claims -->` is a code block of `cenav-cli results --from results/ --claims`."""
    section = readme_section((ROOT / "README.md").read_text(), "claims")
    assert section is not None, ("README.md has no <!-- results:claims --> section; paste the output of "
                                 "`cenav-cli results --from results/ --claims` there, in a code block")
    out = CliRunner().invoke(_app, ["results", "--from", str(ROOT / "results"), "--claims"])
    assert out.exit_code == 0, out.output
    assert section == f"```\n{out.output}```\n", ("README.md's claims block differs from `cenav-cli results --from "
                                                  "results/ --claims`; paste the command's output again")
