"""Is DWA's kept set ever bimodal at a single decision-point state? (docs/DESIGN.md
"Decision point"; issue 10 asks the shipped VelFlow for a dip ratio < 0.5 there.)

Usage:
    .venv/bin/python benchmarks/decision_scan.py --expert ge-velflow \
        --out results/expert_diagnostics/decision_scan.json

For every scene of the grid (box distance, box width, current speed, goal distance;
`cenav.expert.modes.DecisionPoint`), the DWA kept set of the ideal agent at that state
(`dwa_kept_commands`, Table tab:dwa_params, delta = 0.1), split by lateral intent
vy/1.5 + vyaw/1.57 as `cenav-cli expert modes` splits the expert's samples: its size, the
share that turns left and its dip ratio. Also, per speed, the largest lateral offset |y| [m]
that any candidate of the dynamic window reaches within the 1 s horizon: a trajectory passes
beside a centred box only if |y| > box width / 2 + robot radius. With `--expert`, at every
scene whose kept set has two modes (`cenav.expert.modes.two_modes`) the expert's samples are
split the same way, and their mean vx is set beside the kept set's (does it brake as DWA
does?).

The first scan (2026-12-17) began at 0.6 m wide boxes, wider than DWA can pass in one
horizon at any speed, and found no bimodal kept set; the benchmark's boxes are 0.24-0.66 m,
so the grid now starts at 0.2 m.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import torch

from cenav.expert.dwa import DWAParams, dynamic_window, rollout
from cenav.expert.modes import (
    DecisionPoint,
    decision_point_modes,
    dwa_kept_commands,
    kept_set_modes,
    two_modes,
)

DISTANCES = (0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0)  # [m] robot centre to the box's near face
WIDTHS = (0.2, 0.3, 0.4, 0.5, 0.6, 1.0, 1.5, 2.0, 3.0)  # [m] box side across the heading
SPEEDS = (0.0, 0.5, 1.0, 1.5)  # [m/s] current forward speed
GOALS = (3.0, 4.0, 6.0)  # [m] goal straight ahead


def lateral_reach(speed: float, params: DWAParams = DWAParams()) -> float:
    """max |y| [m] over every candidate's rollout (constant-velocity, 1 s) from heading +x
    at forward speed `speed`."""
    v = torch.tensor([[speed, 0.0, 0.0]])
    cand = dynamic_window(v, params, None)  # (1, C, 3)
    traj = rollout(torch.zeros(1, 3), cand, params.dt, params.num_steps, v, (0.0, 0.0, 0.0), 0.0)
    return float(traj[..., 1].abs().max())


@torch.no_grad()
def expert_at(expert: torch.nn.Module, scene: DecisionPoint) -> dict[str, object]:
    """The expert's split at `scene` (256 samples, seed 0) and its mean command vx [m/s]."""
    report = decision_point_modes(expert, n=256, seed=0, scene=scene)
    vx = sum(c.weight * c.centre[0] for c in report.clusters)  # mean vx of the same samples
    return {"left": report.clusters[0].weight, "dip_ratio": report.dip_ratio, "bimodal": report.bimodal, "vx": vx}


def scan(expert: torch.nn.Module | None = None) -> dict[str, object]:
    """The grid's rows (scenes whose goal lies beyond the box) and the lateral reach; with
    `expert`, its split at every scene whose kept set has two modes."""
    rows = []
    for d, w, s, g in itertools.product(DISTANCES, WIDTHS, SPEEDS, GOALS):
        if g <= d + 0.5:
            continue
        scene = DecisionPoint(obstacle_distance=d, obstacle_width=w, goal_distance=g, speed=s)
        modes = kept_set_modes(scene)
        n = int(modes["kept"])
        row: dict[str, object] = {
            "obstacle_distance_m": d, "obstacle_width_m": w, "speed_mps": s, "goal_distance_m": g,
            "kept": n, "left": modes["left"], "dip_ratio": modes["dip_ratio"] if n else None,
        }
        # a dip needs a few commands on each side; 2-command sets are not a distribution
        row["bimodal"] = n >= 10 and two_modes(modes["left"], modes["dip_ratio"])
        if row["bimodal"]:
            row["kept_vx"] = float(dwa_kept_commands(scene)[:, 0].mean())
            if expert is not None:
                row["expert"] = expert_at(expert, scene)
        rows.append(row)
    real = [r for r in rows if r["kept"] >= 10]
    best = min(real, key=lambda r: r["dip_ratio"])
    bimodal = [r for r in rows if r["bimodal"]]
    report: dict[str, object] = {
        "grid": {"obstacle_distance_m": DISTANCES, "obstacle_width_m": WIDTHS, "speed_mps": SPEEDS, "goal_distance_m": GOALS},
        "scenes": len(rows),
        "min_dip_ratio_kept_ge_10": best["dip_ratio"],
        "min_dip_scene": best,
        "bimodal_scenes": len(bimodal),
        "lateral_reach_m": {str(s): lateral_reach(s) for s in SPEEDS},
        "robot_radius_m": DWAParams().robot_radius,
        "rows": rows,
    }
    if expert is not None:
        report["expert_bimodal_where_kept_is"] = sum(bool(r["expert"]["bimodal"]) for r in bimodal)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the JSON report here")
    parser.add_argument("--expert", help="also split this expert's samples (shipped name or checkpoint) where the kept set is bimodal")
    args = parser.parse_args()
    torch.set_num_threads(1)
    expert = None
    if args.expert:
        from cenav.models.shipped import load_expert_named

        expert = load_expert_named(args.expert)[0].float().eval()
        report = scan(expert)
        report["expert_name"] = args.expert
    else:
        report = scan()
    print(f"{report['scenes']} scenes; smallest dip ratio of a kept set with >= 10 commands: "
          f"{report['min_dip_ratio_kept_ge_10']:.2f} at {report['min_dip_scene']}")
    print(f"bimodal kept sets (dip < 0.5, each side >= 25 %): {report['bimodal_scenes']}")
    for s, y in report["lateral_reach_m"].items():
        print(f"speed {s} m/s: candidates reach |y| <= {y:.3f} m within the horizon")
    for r in report["rows"]:
        if r["bimodal"]:
            line = (f"  bimodal kept set: box {r['obstacle_width_m']} m wide, {r['obstacle_distance_m']} m ahead, "
                    f"{r['speed_mps']} m/s, goal {r['goal_distance_m']} m: {r['kept']} commands, "
                    f"left {r['left']:.2f}, dip {r['dip_ratio']:.2f}, vx {r['kept_vx']:.2f}")
            if "expert" in r:
                e = r["expert"]
                line += f" | expert left {e['left']:.2f}, dip {e['dip_ratio']:.2f}, vx {e['vx']:.2f}"
            print(line)
    if expert is not None:
        print(f"expert bimodal where the kept set is: {report['expert_bimodal_where_kept_is']} of {report['bimodal_scenes']}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
