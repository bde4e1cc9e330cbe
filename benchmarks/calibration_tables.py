"""Markdown tables of the benchmark calibration, regenerated from the committed files:
`results/calibration/*.json` and `results/dwa_tuning/go2.json` (docs/DESIGN.md §3 "World").

    .venv/bin/python benchmarks/calibration_tables.py            # print both tables
    .venv/bin/python benchmarks/calibration_tables.py --check README.md docs/DESIGN.md

With --check, each file's text between `<!-- calibration:NAME -->` and
`<!-- /calibration:NAME -->` must equal the table NAME (exit 1 otherwise); `--write`
replaces it.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def _levels(values: list[float]) -> str:
    return " / ".join(f"{v:.2f}" for v in values)


def tuning_table() -> str:
    """One row per searched DWA tuning of go2 (results/dwa_tuning/go2.json)."""
    data = json.loads((RESULTS / "dwa_tuning" / "go2.json").read_text())
    best = data["best"]
    lines = [
        f"| DWA tuning (go2; {data['pairs']} tuning pairs, `{data['suite']}` forests) "
        "| SR 100 / 300 / 500 / 700 | mSR | mSPL | collisions | timeouts |",
        "|---|---|---|---|---|---|",
    ]
    for r in data["rows"]:
        label = f"**{r['label']}** (chosen)" if r["tuning"] == best else r["label"]
        lines.append(f"| {label} | {_levels(r['sr'])} | {r['msr']:.2f} | {r['mspl']:.2f} "
                     f"| {r['collisions']} | {r['timeouts']} |")
    return "\n".join(lines)


def _report_row(path: Path) -> tuple[str, float, float]:
    d = json.loads(path.read_text())
    m = d["metrics"]
    return _levels([m[f"sr_no{n}"] for n in (100, 300, 500, 700)]), m["msr"], m["mspl"]


def worlds_table() -> str:
    """One row per world distribution tried: passable share of random candidate pairs and
    DWA's SR per level (results/calibration/)."""
    cal = RESULTS / "calibration"
    passable = {row["name"]: row["passable"] for row in json.loads((cal / "candidate_passability.json").read_text())}
    trials = {tuple(r["forest"]): r for r in json.loads((cal / "trial_go2_dwa.json").read_text())["rows"]}
    suites = json.loads((cal / "suites.json").read_text())["rows"]
    lines = [
        "| world (reading of l, sides) | passable candidate pairs, r = 0.25 m ; 0.30 ; 0.35 "
        "| DWA ideal agent, SR per level (mSR) | DWA tuned to go2, SR per level (mSR) | where |",
        "|---|---|---|---|---|",
    ]
    for row in suites:  # a handful of distributions, in the order tried
        p = passable.get(row["passability"])
        pas = " ; ".join(_levels(p[k]) for k in ("0.25", "0.30", "0.35")) if p else "—"
        ideal, go2, where = row.get("ideal", "—"), row.get("go2", "—"), row["where"]
        if "ideal_report" in row:
            lv, msr, _ = _report_row(ROOT / row["ideal_report"])
            ideal = f"{lv} ({msr:.2f})"
        if "go2_report" in row:
            lv, msr, _ = _report_row(ROOT / row["go2_report"])
            go2 = f"{lv} ({msr:.2f})"
        if "trial" in row:
            t = trials[tuple(row["trial"])]
            go2 = f"{_levels(t['sr'])} ({t['msr']:.2f}), margin {t['tuning']['safety_margin']} m, cap {t['tuning']['speed_cap']} m/s"
        lines.append(f"| {row['name']} | {pas} | {ideal} | {go2} | {where} |")
    return "\n".join(lines)


TABLES = {"worlds": worlds_table, "tuning": tuning_table}


def _replace(text: str, name: str, table: str) -> str:
    pattern = re.compile(rf"(<!-- calibration:{name} -->\n)(?:.*?\n)?(<!-- /calibration:{name} -->)", re.S)
    return pattern.sub(lambda m: m.group(1) + table + "\n" + m.group(2), text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", nargs="*", type=Path, default=None)
    parser.add_argument("--write", nargs="*", type=Path, default=None)
    args = parser.parse_args()
    tables = {k: f() for k, f in TABLES.items()}
    files = args.check if args.check is not None else args.write
    if files is None:
        for k, t in tables.items():
            print(f"<!-- calibration:{k} -->\n{t}\n<!-- /calibration:{k} -->\n")
        return 0
    bad = 0
    for path in files:
        text = path.read_text()
        new = text
        for k, t in tables.items():
            new = _replace(new, k, t)
        if args.write is not None:
            path.write_text(new)
        elif new != text:
            print(f"{path}: calibration tables differ from results/ (run with --write)", file=sys.stderr)
            bad = 1
    return bad


if __name__ == "__main__":
    sys.exit(main())
