"""Is DWA's kept set ever bimodal at a single decision-point state? (docs/DESIGN.md
"Decision point"; issue 10 asks the shipped VelFlow for a dip ratio < 0.5 there.)

Usage:
    .venv/bin/python benchmarks/decision_scan.py \
        --out results/expert_diagnostics/decision_scan.json

For every scene of the grid (box distance, box width, current speed, goal distance;
`cenav.expert.modes.DecisionPoint`), the DWA kept set of the ideal agent at that state
(`dwa_kept_commands`, Table tab:dwa_params, delta = 0.1), split by lateral intent
vy/1.5 + vyaw/1.57 as `cenav-cli expert modes` splits the expert's samples: its size, the
share that turns left and its dip ratio. Also, per speed, the largest lateral offset |y| [m]
that any candidate of the dynamic window reaches within the 1 s horizon: a trajectory passes
beside a centred box only if |y| > box width / 2 + robot radius.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import torch

from cenav.expert.dwa import DWAParams, dynamic_window, rollout
from cenav.expert.modes import DecisionPoint, dip_ratio, dwa_kept_commands, lateral_intent

DISTANCES = (0.6, 0.8, 1.0, 1.2, 1.5, 2.0)  # [m] robot centre to the box's near face
WIDTHS = (0.6, 1.0, 1.5, 2.0, 3.0)  # [m] box side across the heading
SPEEDS = (0.0, 0.5, 1.0, 1.5)  # [m/s] current forward speed
GOALS = (3.0, 4.0, 6.0)  # [m] goal straight ahead


def lateral_reach(speed: float, params: DWAParams = DWAParams()) -> float:
    """max |y| [m] over every candidate's rollout (constant-velocity, 1 s) from heading +x
    at forward speed `speed`."""
    v = torch.tensor([[speed, 0.0, 0.0]])
    cand = dynamic_window(v, params, None)  # (1, C, 3)
    traj = rollout(torch.zeros(1, 3), cand, params.dt, params.num_steps, v, (0.0, 0.0, 0.0), 0.0)
    return float(traj[..., 1].abs().max())


def scan() -> dict[str, object]:
    """The grid's rows (scenes whose goal lies beyond the box) and the lateral reach."""
    rows = []
    for d, w, s, g in itertools.product(DISTANCES, WIDTHS, SPEEDS, GOALS):
        if g <= d + 0.5:
            continue
        intent = lateral_intent(dwa_kept_commands(DecisionPoint(obstacle_distance=d, obstacle_width=w, goal_distance=g, speed=s)))
        n = int(intent.numel())
        rows.append({
            "obstacle_distance_m": d, "obstacle_width_m": w, "speed_mps": s, "goal_distance_m": g,
            "kept": n,
            "left": float((intent > 0).float().mean()) if n else 0.0,
            "dip_ratio": dip_ratio(intent) if n else None,
        })
    # a dip needs a few commands on each side; 2-command sets are not a distribution
    real = [r for r in rows if r["kept"] >= 10]
    best = min(real, key=lambda r: r["dip_ratio"])
    return {
        "grid": {"obstacle_distance_m": DISTANCES, "obstacle_width_m": WIDTHS, "speed_mps": SPEEDS, "goal_distance_m": GOALS},
        "scenes": len(rows),
        "min_dip_ratio_kept_ge_10": best["dip_ratio"],
        "min_dip_scene": best,
        "bimodal_scenes": sum(1 for r in real if r["dip_ratio"] < 0.5 and 0.25 <= r["left"] <= 0.75),
        "lateral_reach_m": {str(s): lateral_reach(s) for s in SPEEDS},
        "robot_radius_m": DWAParams().robot_radius,
        "rows": rows,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the JSON report here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    report = scan()
    print(f"{report['scenes']} scenes; smallest dip ratio of a kept set with >= 10 commands: "
          f"{report['min_dip_ratio_kept_ge_10']:.2f} at {report['min_dip_scene']}")
    print(f"bimodal kept sets (dip < 0.5, each side >= 25 %): {report['bimodal_scenes']}")
    for s, y in report["lateral_reach_m"].items():
        print(f"speed {s} m/s: candidates reach |y| <= {y:.3f} m within the horizon")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
