"""The paper's tables from a folder of hand-made records: mean ± std over seeds, n, paper beside."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from cenav.errors import ConfigError
from cenav.results.paper import PAPER, ROWS, paper_value, row
from cenav.results.record import ResultRecord, SuiteInfo, load_records
from cenav.results.tables import build_table, stat, table_json, table_markdown

Make = Callable[..., ResultRecord]


def _three_cenav_seeds(make: Make) -> list[ResultRecord]:
    # mSR 0.5, 0.3, 0.4 -> mean 0.4, std sqrt((0.1² + 0.1² + 0²) / 2) = 0.1; ETT 0.5, 1, 1.5 h
    return [make("cenav", (1.0, 0.6, 0.2, 0.2), seed=0, ett_s=1800.0),
            make("cenav", (0.8, 0.4, 0.0, 0.0), seed=1, ett_s=3600.0),
            make("cenav", (0.9, 0.5, 0.1, 0.1), seed=2, ett_s=5400.0)]


def test_stat_is_the_mean_and_the_sample_std() -> None:
    s = stat([0.5, 0.3, 0.4])
    assert s is not None and s.n == 3
    assert s.mean == pytest.approx(0.4) and s.std == pytest.approx(0.1)
    one = stat([0.7])
    assert one is not None and one.std is None and one.n == 1
    assert stat([]) is None


def test_the_main_table_averages_seeds_and_says_what_is_not_measured(make: Make, write_records) -> None:
    folder = write_records([*_three_cenav_seeds(make), make("dwa", (0.6, 0.2, 0.0, 0.0)),
                            make("dwa", (0.1, 0.1, 0.1, 0.1), job_id="quick-dwa",
                                 suite=SuiteInfo("quick", 2, "d" * 64))])  # another suite: not in the table
    table = build_table("main", load_records(folder))
    by = {r.paper.label: r for r in table.rows}
    ours = by["Ours"].cells
    assert by["Ours"].n == 3
    assert ours["msr"].stat.mean == pytest.approx(0.4) and ours["msr"].stat.std == pytest.approx(0.1)
    assert ours["mspl"].stat.mean == pytest.approx(0.36)  # SPL = 0.9 SR
    assert ours["ett_h"].stat.mean == pytest.approx(1.0) and ours["ett_h"].stat.std == pytest.approx(0.5)
    assert ours["msr"].paper == 0.8575 and ours["ett_h"].paper == 6
    assert by["DWA"].n == 1 and by["DWA"].cells["msr"].stat.mean == pytest.approx(0.2)
    assert by["BC"].n == 0 and by["BC"].cells["msr"].stat is None

    md = table_markdown(table)
    lines = {line.split(" | ")[0].lstrip("| "): line for line in md.splitlines() if line.startswith("| ")}
    assert lines["Ours"] == ("| Ours | go2 | 3 | 0.400 ± 0.100 [0.8575] | 0.360 ± 0.090 [0.8190] "
                             "| 1.00 ± 0.50 [6] |")
    assert lines["DWA"] == "| DWA | go2 | 1 | 0.200 [0.6400] | 0.180 [0.6022] | N/A |"
    assert lines["BC"] == "| BC | go2 | 0 | not measured [0.0275] | not measured [0.0253] | N/A |"
    assert "Training budget per run: 30 min. Machine: 2 cores, torch 2.13.0, cpu, 1 thread(s) per run." in md
    assert "paper v2" in md

    js = table_json(table)
    ours_js = next(r for r in js["rows"] if r["method"] == "Ours")
    assert ours_js["cells"]["msr"]["n"] == 3 and ours_js["cells"]["msr"]["std"] == pytest.approx(0.1)
    assert sorted(ours_js["cells"]["msr"]["jobs"]) == ["e-cenav-go2-0", "e-cenav-go2-1", "e-cenav-go2-2"]


def test_the_ablation_table_has_per_level_cells(make: Make, write_records) -> None:
    table = build_table("ablation", load_records(write_records(_three_cenav_seeds(make))))
    cenav = table.rows[0]
    assert cenav.paper.label == "CE-Nav"
    assert cenav.cells["sr_no100"].stat.mean == pytest.approx(0.9)
    assert cenav.cells["sr_no300"].stat.std == pytest.approx(0.1)
    assert cenav.cells["spl_no700"].stat.mean == pytest.approx(0.09)
    assert "| CE-Nav | go2 | 3 | 0.900 ± 0.100 [1.00] | 0.810 ± 0.090 [0.9796] |" in table_markdown(table)


def test_the_cross_table_rows_are_cenav_on_each_robot(make: Make, write_records) -> None:
    folder = write_records([make("cenav", (0.8, 0.8, 0.8, 0.8), robot="spot"), *_three_cenav_seeds(make)])
    table = build_table("cross", load_records(folder))
    assert [(r.paper.robot, r.n) for r in table.rows] == [("go2", 3), ("spot", 1), ("magicdog", 0), ("h1", 0),
                                                          ("hummingbird", 0)]
    assert table.rows[1].cells["msr"].stat.mean == pytest.approx(0.8)


def test_records_of_one_cell_with_different_budgets_are_refused(make: Make, write_records) -> None:
    folder = write_records([make("cenav", (0.5, 0.5, 0.5, 0.5), seed=0),
                            make("cenav", (0.5, 0.5, 0.5, 0.5), seed=1, minutes=60.0)])
    with pytest.raises(ConfigError, match=r"row 'Ours'.*training budget: 30 min .*60 min"):
        build_table("main", load_records(folder))


def test_a_partial_evaluation_never_joins_a_cell(make: Make, write_records) -> None:
    """A record of the first N pairs per level passed for another seed of the cell (the GE-only
    row went from n=3 to n=4 with a 2-pair evaluation among them)."""
    from dataclasses import replace

    from cenav.results.record import LevelResult

    whole = make("dwa", (0.5, 0.5, 0.5, 0.5), seed=0)
    few = replace(make("dwa", (1.0, 0.5, 0.5, 0.0), seed=1),
                  levels=tuple(LevelResult(lv.num_obstacles, 2, lv.sr, lv.spl) for lv in whole.levels))
    folder = write_records([whole, few])
    with pytest.raises(ConfigError, match=r"row 'DWA'.*episodes per level: 100/100/100/100 .*2/2/2/2"):
        build_table("main", load_records(folder))
    marked = replace(few, spec={"evaluate": {"pairs_per_level": 2}, "adapt": None})
    with pytest.raises(ConfigError, match=r"row 'DWA': alone.json evaluated only 2 pair\(s\) per level"):
        build_table("main", [(Path("alone.json"), marked)])


def test_records_of_one_cell_with_different_experts_are_refused(make: Make, write_records) -> None:
    from dataclasses import replace

    from cenav.results.record import ExpertInfo

    other = replace(make("cenav", (0.5, 0.5, 0.5, 0.5), seed=1),
                    expert=ExpertInfo("ge-velflow", "cd" * 32, "/x/ge-velflow.pt"))
    folder = write_records([make("cenav", (0.5, 0.5, 0.5, 0.5), seed=0), other])
    with pytest.raises(ConfigError, match=r"row 'Ours'.*expert checksum: abab.*cdcd"):
        build_table("main", load_records(folder))


def test_paper_numbers_are_the_papers_and_the_service_uses_the_same() -> None:
    from server.experiments import PAPER as SERVICE_PAPER

    assert row("ablation", "pure-rl").values["sr_no300"] == 0.64  # tab:ablation_results
    assert row("cross", "cenav", "h1").values["msr"] == 0.7450  # tab:cross_embodiment
    assert paper_value(row("ablation", "cenav"), "msr") == pytest.approx(0.8575)  # = Table 2's "Ours"
    assert {t: {k: dict(v) for k, v in rows.items()} for t, rows in PAPER.items()} == SERVICE_PAPER
    assert [r.label for r in ROWS["main"]] == ["DWA", "BC", "DP", "NavRL", "Ours"]


def test_an_unknown_table_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--table must be one of"):
        build_table("appendix", [])
