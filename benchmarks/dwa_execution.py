"""Which command should drive the agent while expert data is recorded? (docs/DESIGN.md §3
"Which command DWA executes"; issue 10.)

Evaluates, on one robot over suite v2 (first `--pairs-per-level` pairs of each level):
- DWA executing its argmax (`execute="best"`, the classical planner);
- DWA executing one kept candidate drawn uniformly per step (`execute="kept"`): the policy
  that VelFlow, a density over the kept set sampled once per step, represents;
- a scan-blind goal seeker: vx, vy = v_max·(unit goal direction), vyaw = clip(goal bearing,
  ±1 rad/s). An expert that does not beat it does not use its scan.

    .venv/bin/python benchmarks/dwa_execution.py --robot ideal --pairs-per-level 50 \
        --out results/dwa_execution/ideal.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from cenav.embodiments.profiles import resolve_profile
from cenav.eval.outcome import Outcome
from cenav.eval.runner import evaluate
from cenav.eval.suite import get_suite
from cenav.expert.dwa import DWAPolicy
from cenav.expert.dwa_tuning import dwa_params_for
from cenav.sim.observation import Observation


class GoalSeeker:
    """Scan-blind reference: full speed along the unit goal direction, turning to face it."""

    def __init__(self, v_max: float) -> None:
        self.v_max = v_max

    def reset(self, mask: Tensor | None = None) -> None:
        """Memoryless."""

    def act(self, obs: Observation) -> Tensor:
        """(E, 3): v = v_max·(gx, gy), vyaw = clip(atan2(gy, gx), -1, 1) [rad/s]."""
        g = obs.state[:, :2]
        return torch.cat([self.v_max * g, torch.atan2(g[:, 1], g[:, 0]).clamp(-1.0, 1.0)[:, None]], dim=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ideal")
    ap.add_argument("--suite", default="paper")
    ap.add_argument("--pairs-per-level", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    suite = get_suite(args.suite)
    if args.pairs_per_level:
        suite = suite.first_pairs(args.pairs_per_level)
    profile = None if args.robot == "ideal" else resolve_profile(args.robot)
    params = dwa_params_for(profile)
    limits = None if profile is None else profile.limits
    v_max = params.max_speed if profile is None else profile.limits.vx
    policies = {
        "DWA, argmax executed": DWAPolicy(params, limits),
        "DWA, a kept candidate executed": DWAPolicy(params, limits, execute="kept", seed=args.seed),
        "goal seeker (scan-blind)": GoalSeeker(v_max),
    }
    rows = []
    for label, policy in policies.items():
        t0 = time.perf_counter()
        rep = evaluate(policy, args.robot, suite, seed=args.seed, keep_trajectories=False, policy_name=label)
        rows.append({
            "policy": label, "sr": [lv.sr for lv in rep.levels], "spl": [lv.spl for lv in rep.levels],
            "msr": rep.metrics["msr"], "mspl": rep.metrics["mspl"],
            "collision_share": float(np.mean(rep.outcome == Outcome.COLLISION)),
            "timeout_share": float(np.mean(rep.outcome == Outcome.TIMEOUT)),
            "seconds": time.perf_counter() - t0,
        })
        print(f"{label:34s} SR {' / '.join(f'{v:.2f}' for v in rows[-1]['sr'])}  mSR {rows[-1]['msr']:.3f} "
              f"collisions {rows[-1]['collision_share']:.2f}  ({rows[-1]['seconds']:.0f} s)", flush=True)
    data = {
        "robot": args.robot, "pairs_per_level": args.pairs_per_level, "seed": args.seed,
        "suite": {"name": suite.name, "version": suite.version, "checksum": get_suite(args.suite).checksum},
        "levels": [int(n) for n in suite.levels], "threads": args.threads, "machine": platform.machine(),
        "torch": torch.__version__, "rows": rows,
    }
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
