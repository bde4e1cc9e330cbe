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


FACTORS = (  # (folder under results/expert_factors, executed command, velocity dropout)
    ("argmax", "DWA's argmax", "0"),
    ("kept", "a kept candidate", "0"),
    ("kept-vd", "a kept candidate", "0.5"),
)


def factors_table() -> str:
    """GE-only SR (T = 1; regression: its output) of the paper-scale experts for each way of
    making the data and training (results/expert_factors/<variant>/<robot>-<kind>.json),
    next to the scan-blind goal seeker and DWA (results/dwa_execution/ideal.json)."""
    ref = json.loads((RESULTS / "dwa_execution" / "ideal.json").read_text())
    go2 = json.loads((RESULTS / "calibration" / "dwa-go2-paper-v2.json").read_text())["metrics"]
    go2_dwa = f"{_levels([go2[f'sr_no{n}'] for n in (100, 300, 500, 700)])} ({go2['msr']:.3f}), tuned to go2"
    lines = [
        "| data: command executed | velocity dropout | expert | ideal agent: SR 100 / 300 / 500 / 700 (mSR) "
        "| go2: SR 100 / 300 / 500 / 700 (mSR) |",
        "|---|---|---|---|---|",
    ]
    for r in ref["rows"]:
        cell = go2_dwa if r["policy"].startswith("DWA, argmax") else "—"
        lines.append(f"| — | — | {r['policy']} | {_levels(r['sr'])} ({r['msr']:.3f}) | {cell} |")
    for folder, executed, dropout in FACTORS:
        for kind in ("velflow", "regression", "diffusion"):
            cells = []
            for robot in ("ideal", "go2"):
                f = RESULTS / "expert_factors" / folder / f"{robot}-{kind}.json"
                if not f.is_file():
                    cells.append("not measured")
                    continue
                d = json.loads(f.read_text())
                row = next(r for r in d["rows"] if r["rule"] in ("T=1.0", "default"))
                cells.append(f"{_levels(row['sr'])} ({row['msr']:.3f})")
            if cells == ["not measured", "not measured"]:
                continue
            lines.append(f"| {executed} | {dropout} | {kind} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def probe_table() -> str:
    """The 2,000-step regression probe over the velocity dropout p
    (results/expert_factors/probe-p*.json, `benchmarks/copycat_probe.py`)."""
    files = sorted((RESULTS / "expert_factors").glob("probe-p*.json"), key=lambda f: json.loads(f.read_text())["p"])
    lines = [
        "| velocity dropout p | error to the mean kept command near obstacles, vx / vy / vyaw: model (copying the velocity) "
        "| ideal agent, first 50 pairs per level: SR 100 / 300 / 500 / 700 | mSR |",
        "|---|---|---|---|",
    ]
    for f in files:
        d = json.loads(f.read_text())
        e = d["kept_mean_error"]["near"]
        err = " / ".join(f"{m:.3f} ({c:.3f})" for m, c in zip(e["model"], e["copy_velocity"], strict=True))
        lines.append(f"| {d['p']:g} | {err} | {_levels(d['ideal_sr'])} | {d['ideal_msr']:.3f} |")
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


def dagger_table() -> str:
    """GE-only SR over plant-noise seeds 0-2, held-out NLL, the brake states and the
    decision points of each expert of the relabelling study (results/expert_dagger/:
    variants.json names them, evals/<name>-<robot>-seed<k>.json, and the measure file that
    a variant names, measure.json by default). The held-out NLL is the mean, with the median
    where the measure file has it (measure-weighting.json: the mean is outlier-dominated)."""
    d = RESULTS / "expert_dagger"
    variants = json.loads((d / "variants.json").read_text())
    measures = {f: json.loads((d / f).read_text())["models"] for f in {v.get("measure", "measure.json") for v in variants.values()}}
    lines = [
        "| expert | trained | ideal agent: SR 100 / 300 / 500 / 700 (mSR ± sd) | go2: SR 100 / 300 / 500 / 700 (mSR ± sd) "
        "| held-out NLL: DWA's data ; relabelled, mean (median) | vx at DWA's brake states (labels; current) "
        "| bimodal decision points |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, v in variants.items():
        cells = []
        for robot in ("ideal", "go2"):
            runs = [json.loads((d / "evals" / f"{name}-{robot}-seed{k}.json").read_text())["metrics"] for k in (0, 1, 2)]
            sr = [sum(r[f"sr_no{n}"] for r in runs) / 3 for n in (100, 300, 500, 700)]
            msr = [r["msr"] for r in runs]
            mean = sum(msr) / 3
            sd = (sum((x - mean) ** 2 for x in msr) / 2) ** 0.5
            cells.append(f"{_levels(sr)} ({mean:.3f} ± {sd:.3f})")
        m = measures[v.get("measure", "measure.json")][v.get("measured_as", name)]
        b = m["brake_states"]
        nll = [f"{m[f'nll_{d}_heldout']:.3f}" + (f" ({m[f'nll_{d}_heldout_median']:.3f})"
                                                   if f"nll_{d}_heldout_median" in m else "") for d in ("dwa", "dagger")]
        lines.append(f"| {v['label']} | {v['trained']} | {cells[0]} | {cells[1]} | {nll[0]} ; {nll[1]} "
                     f"| {b['model_vx']:.2f} ({b['label_vx']:.2f}; {b['current_vx']:.2f}) "
                     f"| {m['bimodal_scenes']} of {len(m['scenes'])} |")
    return "\n".join(lines)


TABLES = {"dagger": dagger_table, "sim2sim": sim2sim_table, "worlds": worlds_table, "tuning": tuning_table, "tuning-robots": robot_tuning_table, "stage1": stage1_table, "sampling": sampling_table, "factors": factors_table, "probe": probe_table}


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
