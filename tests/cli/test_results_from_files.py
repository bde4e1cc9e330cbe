"""`cenav-cli results --from results/ ...`: tables and claims from files, no service; a bad
file is one `error:` line naming the file and the field, exit 2."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.results.record import (
    CurvePoint,
    LevelResult,
    MachineInfo,
    ResultRecord,
    RunConfig,
    SuiteInfo,
    load_records,
)
from cenav.results.tables import build_table, table_markdown


def _record(method: str, sr: float, seed: int = 0) -> ResultRecord:
    trained = method in ("cenav", "pure-rl")
    levels = tuple(LevelResult(n, 100, sr, sr / 2) for n in (100, 300, 500, 700))
    curve = (CurvePoint(900.0, 10, sr / 2), CurvePoint(1800.0, 20, sr)) if trained else ()
    return ResultRecord(
        method=method, job_id=f"j-{method}-{seed}", adapt_job_id="a" if trained else None, experiment_id=None,
        config=RunConfig("go2", method, method if trained else None, seed, 30.0 if trained else None,
                         20 if trained else None, 1024 if trained else None, 1),
        suite=SuiteInfo("paper", 2, "e" * 64), levels=levels, msr=sr, mspl=sr / 2,
        ett_s=1800.0 if trained else None, time_to_90_s=1800.0 if trained else None, curve=curve, expert=None,
        git_commit="abc", machine=MachineInfo(2, "2.13.0", "cpu", 1), spec={"evaluate": {}},
        exported_at="2026-12-15T17:00:00Z",
    )


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    for rec in (_record("cenav", 0.5, 0), _record("cenav", 0.3, 1), _record("pure-rl", 0.2), _record("dwa", 0.1)):
        rec.save(tmp_path / "results" / f"{rec.job_id}.json")
    return tmp_path / "results"


def test_the_markdown_table_is_the_library_table(folder: Path) -> None:
    out = CliRunner().invoke(_app, ["results", "--from", str(folder), "--table", "ablation", "--format", "md"])
    assert out.exit_code == 0, out.output
    assert out.output == table_markdown(build_table("ablation", load_records(folder)))
    assert "| CE-Nav | go2 | 2 | 0.400 ± 0.141 [1.00] |" in out.output


def test_the_json_table_holds_mean_std_n_and_paper(folder: Path) -> None:
    out = CliRunner().invoke(_app, ["results", "--from", str(folder), "--table", "main", "--format", "json"])
    assert out.exit_code == 0, out.output
    table = json.loads(out.output)
    ours = next(r for r in table["rows"] if r["method"] == "Ours")
    assert ours["cells"]["msr"]["n"] == 2 and ours["cells"]["msr"]["mean"] == pytest.approx(0.4)
    assert ours["cells"]["msr"]["paper"] == 0.8575


def test_claims_print_one_line_per_claim_with_a_verdict(folder: Path) -> None:
    out = CliRunner().invoke(_app, ["results", "--from", str(folder), "--claims"])
    assert out.exit_code == 0, out.output
    lines = out.output.splitlines()
    assert len(lines) == 12
    assert all(line.startswith(("[holds] ", "[does not hold] ", "[not measured] ")) for line in lines)
    assert lines[0].startswith("[not measured] cenav mSR > pure-rl")  # one pure-rl seed: no std
    assert "> 1.00x" in lines[1]  # pure-rl's curve ends at 0.2 < cenav's final 0.4 (mean)
    assert lines[2].startswith("[holds] ETT ratio on the paper suite") and "> 1.00x" in lines[2]  # 0.2 < 0.4


def test_claims_read_the_longer_pure_rl_runs_from_ett_or_from_the_option(folder: Path, tmp_path: Path) -> None:
    import dataclasses

    rec = _record("pure-rl", 0.45, seed=5)
    rec = dataclasses.replace(rec, job_id="j-long", config=dataclasses.replace(rec.config, minutes=90.0))
    rec.save(folder / "ett" / "j-long.json")
    (folder / "ett" / "SEPARATE.md").write_text("# Separate: longer pure-rl runs\n")
    out = CliRunner().invoke(_app, ["results", "--from", str(folder), "--claims"])
    assert out.exit_code == 0, out.output
    lines = out.output.splitlines()
    assert "(go2; pure-rl: the 1 run(s) of 90 min given for it)" in lines[1]
    assert "measured 1.00x (target val SR 0.400, reached after 1800 s" in lines[1]  # the long run's curve
    assert "pure-rl 0.200 after 30 min (n=1), 0.450 after 90 min (n=1)" in lines[2]  # both budgets, 0.45 >= 0.4
    assert lines[2].startswith("[holds] ETT ratio on the paper suite: ") and "1.00x < ratio <= 3.00x" in lines[2]
    moved = tmp_path / "elsewhere"
    (folder / "ett").rename(moved)
    out = CliRunner().invoke(_app, ["results", "--from", str(folder), "--claims", "--ett-from", str(moved)])
    assert out.exit_code == 0 and out.output.splitlines()[2] == lines[2], out.output
    (moved / "SEPARATE.md").unlink()
    moved.rename(folder / "ett")  # unmarked: --from would read it as Table 1 cells too
    out = CliRunner().invoke(_app, ["results", "--from", str(folder), "--claims"])
    assert out.exit_code != 0 and "but no SEPARATE.md" in str(out.exception), out.output


def _run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from cenav.cli.main import app

    old = sys.argv
    sys.argv = ["cenav-cli", *argv]
    try:
        with pytest.raises(SystemExit) as exc:
            app()
    finally:
        sys.argv = old
    return int(exc.value.code), capsys.readouterr().err


def test_a_malformed_file_is_one_error_line_naming_file_and_field(
        folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = folder / "j-dwa-0.json"
    data = json.loads(bad.read_text())
    data["levels"][0]["sr"] = "high"
    bad.write_text(json.dumps(data))
    code, err = _run_main(["results", "--from", str(folder), "--table", "main"], capsys)
    assert code == 2
    assert err.strip().splitlines() == [f"error: {bad}: field 'levels[0].sr': must be a finite number, got 'high'"]


@pytest.mark.parametrize("argv", [["--from", "{f}"], ["--from", "{f}", "--table", "appendix"],
                                  ["--from", "{f}", "--table", "main", "--format", "tex"], ["--claims"],
                                  ["--from", "{f}", "--table", "main", "--ett-from", "{f}"],
                                  ["--from", "{f}", "--claims", "--ett-from", "{f}/nowhere"],
                                  ["--from", "{f}", "--claims", "--ett-from", "{f}"]])  # the same runs twice
def test_bad_options_are_one_error_line(folder: Path, capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    code, err = _run_main(["results", *(a.format(f=folder) for a in argv)], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("error: "), err


def test_a_table_no_file_fills_says_what_the_files_hold(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """It printed an all-'not measured' table, as for an empty folder, and said nothing."""
    import dataclasses

    from cenav.cli.main import app

    rec = _record("dwa", 0.5)
    rec = dataclasses.replace(rec, config=dataclasses.replace(rec.config, robot="widebot"))
    rec.save(tmp_path / "res" / "w.json")
    (tmp_path / "empty").mkdir()
    for folder, said in ((tmp_path / "res", "note: 1 results file(s) read from "), (tmp_path / "empty", "holds no results file")):
        sys.argv = ["cenav-cli", "results", "--from", str(folder), "--table", "main"]
        with pytest.raises(SystemExit) as done:
            app()
        out = capsys.readouterr()
        assert done.value.code in (0, None) and "| DWA |" in out.out
        assert said in out.err, out.err
    sys.argv = ["cenav-cli", "results", "--from", str(tmp_path / "res"), "--table", "main"]
    with pytest.raises(SystemExit):
        app()
    err = capsys.readouterr().err
    assert "none of them a cell of table main" in err and "they hold: dwa on widebot, suite paper" in err, err
