"""Markdown tables of README.md and docs/DESIGN.md, regenerated from the committed results
files: the benchmark calibration (`results/calibration/*.json`, `results/dwa_tuning/*.json`;
docs/DESIGN.md §3 "World"), the paper-scale stage 1 (`results/stage1/*.json`) and the GE-only
sampling rules (`results/expert_sampling/*.json`; §3 "Sampling the expert").

    .venv/bin/python benchmarks/results_tables.py            # print both tables
    .venv/bin/python benchmarks/results_tables.py --check README.md docs/DESIGN.md

With --check, each file's text between `<!-- table:NAME -->` and
`<!-- /table:NAME -->` must equal the table NAME (exit 1 otherwise); `--write`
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


def robot_tuning_table() -> str:
    """One row per robot with a committed search (results/dwa_tuning/<robot>.json): the
    untuned default `DWATuning()` (margin 0.10 m, no cap, motion model, the controller's
    window) against the chosen row, on the tuning forests."""
    lines = ["| robot | tuning pairs per level | default DWATuning() mSR (SR per level) "
             "| chosen tuning | chosen mSR (SR per level) | collisions / timeouts (chosen) |",
             "|---|---|---|---|---|---|"]
    default = {"safety_margin": 0.1, "speed_cap": None, "motion_model": True, "controller_accel": True}
    for path in sorted((RESULTS / "dwa_tuning").glob("*.json")):
        data = json.loads(path.read_text())
        rows = {json.dumps(r["tuning"], sort_keys=True): r for r in data["rows"]}
        base = rows[json.dumps(default, sort_keys=True)]
        best = rows[json.dumps(data["best"], sort_keys=True)]
        lines.append(f"| {data['robot']} | {data['pairs'] // 4} | {base['msr']:.3f} ({_levels(base['sr'])}) "
                     f"| {best['label']} | {best['msr']:.3f} ({_levels(best['sr'])}) "
                     f"| {best['collisions']} / {best['timeouts']} |")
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


def stage1_table() -> str:
    """One row per paper-scale expert (results/stage1/<kind>.json)."""
    ds = json.loads((RESULTS / "stage1" / "dataset.json").read_text())
    lines = [
        f"| expert ({ds['pairs']:,} pairs, {ds['states']:,} states) | parameters | held-out loss "
        "| steps of 512 pairs (best) | training time, 1 thread | shipped as |",
        "|---|---|---|---|---|---|",
    ]
    for kind in ("velflow", "regression", "diffusion"):
        d = json.loads((RESULTS / "stage1" / f"{kind}.json").read_text())
        m, man = d["metrics"], d["manifest"]
        loss = man["loss_name"]
        lines.append(
            f"| {kind} | {man['parameters'] / 1e6:.2f} M | {loss} **{man['heldout_loss']:.4f}** "
            f"| {int(m['train/steps']):,} ({int(m['train/best_step']):,}) | {m['train/seconds'] / 60:.0f} min "
            f"| `{d['shipped_as']}` ({man['sha256'][:10]}…) |"
        )
    return "\n".join(lines)


def sampling_table() -> str:
    """GE-only SR of each expert under each sampling rule (results/expert_sampling/*.json)."""
    lines = [
        "| robot | expert | rule | SR 100 / 300 / 500 / 700 | mSR | mSPL | collisions |",
        "|---|---|---|---|---|---|---|",
    ]
    order = {"ideal": 0, "go2": 1}
    files = sorted((RESULTS / "expert_sampling").glob("*.json"),
                   key=lambda f: (order.get(f.stem.split("-")[0], 9), f.stem))
    for robot in order:  # the reference: DWA on the same pairs (tuned to go2 for go2)
        d = json.loads((RESULTS / "calibration" / f"dwa-{robot}-paper-v2.json").read_text())
        m = d["metrics"]
        coll = sum(lv["collisions"] for lv in d["levels"]) / sum(lv["episodes"] for lv in d["levels"])
        lines.append(f"| {robot} | DWA (reference) | — | {_levels([m[f'sr_no{n}'] for n in (100, 300, 500, 700)])} "
                     f"| {m['msr']:.3f} | {m['mspl']:.3f} | {coll:.2f} |")
    for f in files:
        d = json.loads(f.read_text())
        for r in d["rows"]:
            lines.append(f"| {d['robot']} | {d['expert']} | {r['rule']} | {_levels(r['sr'])} | {r['msr']:.3f} "
                         f"| {r['mspl']:.3f} | {r['collision_share']:.2f} |")
    return "\n".join(lines)


def sim2sim_table() -> str:
    """The sim-to-sim check of issue 13 (results/sim2sim/): the refiner trained on the plant
    identified from the MuJoCo Go2, on that plant and on the MuJoCo Go2, next to DWA."""
    d = RESULTS / "sim2sim"
    sysid = json.loads((d / "sysid-go2.json").read_text())
    rows = [("refiner (cenav) trained 15 min on the identified plant", "identified plant (fast sim)",
             "cenav-identified-plant.json"),
            ("same refiner", "MuJoCo Go2", "cenav-mujoco-go2.json"),
            ("DWA tuned to go2", "MuJoCo Go2", "dwa-mujoco-go2.json")]
    te = sysid["tracking_error_m"]
    lines = [
        f"Identified plant: tracking error {te['identified']:.3f} m against the MuJoCo Go2's {te['source']:.3f} m "
        f"({100 * (te['identified'] / te['source'] - 1):+.0f} %), from {sysid['steps'] // 10} s of commands.",
        "",
        "| policy | robot | pairs per level | SR 100 / 300 / 500 / 700 | mSR | mSPL |",
        "|---|---|---|---|---|---|",
    ]
    for label, robot, name in rows:
        f = d / name
        if not f.is_file():
            lines.append(f"| {label} | {robot} | — | not measured | — | — |")
            continue
        r = json.loads(f.read_text())
        m = r["metrics"]
        n = r.get("pairs_per_level") or "all"
        lines.append(f"| {label} | {robot} | {n} | {_levels([m[f'sr_no{k}'] for k in (100, 300, 500, 700)])} "
                     f"| {m['msr']:.2f} | {m['mspl']:.2f} |")
    return "\n".join(lines)


TABLES = {"sim2sim": sim2sim_table, "worlds": worlds_table, "tuning": tuning_table, "tuning-robots": robot_tuning_table, "stage1": stage1_table, "sampling": sampling_table}


def _replace(text: str, name: str, table: str) -> str:
    pattern = re.compile(rf"(<!-- table:{name} -->\n)(?:.*?\n)?(<!-- /table:{name} -->)", re.S)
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
            print(f"<!-- table:{k} -->\n{t}\n<!-- /table:{k} -->\n")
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
            print(f"{path}: tables differ from results/ (run with --write)", file=sys.stderr)
            bad = 1
    return bad


if __name__ == "__main__":
    sys.exit(main())
