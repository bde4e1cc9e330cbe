"""How each built-in plant's tracking error splits into drift and the rest, and why H1's
cannot be calibrated without drift under our protocol (docs/DESIGN.md "Table 3 on our
robot models").

Usage:
    .venv/bin/python benchmarks/tracking_decomposition.py \
        --out results/calibration/tracking_decomposition.json

Per robot, with the protocol of `cenav.embodiments.tracking` (256 trials, seed 0):
- `error_m`: the calibrated plant;
- `no_noise_error_m`: the same plant with `noise_std` = 0 (latency, lag, gain, sway only);
- `rest_error_m`: a robot that never moves (the protocol's scale);
- `no_noise_share`: no_noise_error_m / error_m.
For H1 also the noise std [m/s] that gives the paper's 1.56 m at each correlation time
(bisection, 14 steps), and the largest noise-free error over a grid of tracking gains and
yaw time constants (how far lag and under-tracking alone can go).
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import replace
from pathlib import Path

from cenav.embodiments import PAPER_TRACKING_ERROR, Axes, RobotProfile, get_profile, tracking_error

ZERO = Axes(0.0, 0.0, 0.0)


def _error(profile: RobotProfile, **controller: object) -> float:
    """Tracking error [m] of `profile` with the given ControllerParams fields replaced."""
    plant = replace(profile, controller=replace(profile.controller, **controller))
    return tracking_error(plant, num_trials=256, seed=0).error_m


def _noise_for(profile: RobotProfile, target_m: float, correlation_s: float) -> float:
    """Noise std [m/s] (same on every axis) at which the error is `target_m`: bisection in
    [0, 1] m/s, 14 steps (error grows with the std)."""
    lo, hi = 0.0, 1.0
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        if _error(profile, noise_std=Axes(mid, mid, mid), noise_correlation_time=correlation_s) < target_m:
            lo = mid
        else:
            hi = mid
    return round(0.5 * (lo + hi), 3)


def decomposition() -> dict[str, object]:
    """The measurements described in the module docstring."""
    robots = {}
    for name, paper in PAPER_TRACKING_ERROR.items():
        p = get_profile(name)
        full = tracking_error(p, num_trials=256, seed=0)
        quiet = _error(p, noise_std=ZERO)
        robots[name] = {
            "paper_m": paper, "error_m": round(full.error_m, 3), "no_noise_error_m": round(quiet, 3),
            "rest_error_m": round(full.rest_error_m, 3), "no_noise_share": round(quiet / full.error_m, 2),
            "noise_std": [p.controller.noise_std.vx, p.controller.noise_std.vy, p.controller.noise_std.vyaw],
            "noise_correlation_time_s": p.controller.noise_correlation_time,
        }
    h1 = get_profile("h1")
    noise_for_paper = {str(tau): _noise_for(h1, PAPER_TRACKING_ERROR["h1"], tau) for tau in (1.0, 2.0, 5.0, 10.0)}
    grid = []
    for gx, gyaw, tau_yaw in itertools.product((0.7, 0.6, 0.5), (0.6, 0.5, 0.4), (0.6, 1.0)):
        c = h1.controller
        grid.append({"gain_vx": gx, "gain_vyaw": gyaw, "tau_vyaw_s": tau_yaw, "error_m": round(_error(
            h1, noise_std=ZERO, tracking_gain=Axes(gx, c.tracking_gain.vy, gyaw),
            time_constant=Axes(c.time_constant.vx, c.time_constant.vy, tau_yaw)), 3)})
    return {
        "protocol": "cenav.embodiments.tracking (10 s, 2 s segments, commands 0.6 x each robot's limits), "
                    "256 trials, seed 0",
        "robots": robots,
        "h1_noise_std_for_paper_m_per_s": noise_for_paper,
        "h1_no_noise_gain_grid": grid,
        "h1_no_noise_grid_max_m": max(g["error_m"] for g in grid),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="JSON file to write")
    args = parser.parse_args()
    out = decomposition()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    for name, r in out["robots"].items():  # type: ignore[union-attr]
        print(f"{name:12s} error {r['error_m']:.3f}  no noise {r['no_noise_error_m']:.3f} "
              f"({r['no_noise_share']:.2f})  at rest {r['rest_error_m']:.3f}  paper {r['paper_m']:.2f}")
    print("h1 noise std for 1.56 m by correlation time [s]:", out["h1_noise_std_for_paper_m_per_s"])
    print("h1 largest noise-free error over the gain grid:", out["h1_no_noise_grid_max_m"])


if __name__ == "__main__":
    main()
