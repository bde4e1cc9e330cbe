"""DWA tuned to a robot (paper §4 Main Results: "carefully tuned dynamics parameters to
match the Go2 robot").

The planner itself is `cenav.expert.dwa`; this module says how it is configured for one
robot and how that configuration is searched. Three knobs (docs/DESIGN.md §3 "DWA tuned to
a robot"):
- `safety_margin` [m], added to the robot's radius (covers sway and noise, which the
  rollouts do not model);
- `speed_cap` [m/s], a cap on |vx| and |vy| below the robot's limits;
- `motion_model`: roll the candidates out with the controller's latency and first-order lag
  (`DWAParams.latency`, `response_time`), i.e. predict the motion the command will meet,
  instead of the ideal agent's instantaneous response;
- `controller_accel`: the dynamic window from the controller's acceleration limits (True)
  or from Table tab:dwa_params (False: 1.5 / -5.0 m/s^2, which lets DWA command a hard
  brake that the lagging controller then turns into the deceleration it can do).
The objective of the search is DWA's own mSR on held-out tuning forests
(`tuning_suite_spec`), never on the evaluation suite. The chosen tuning of each built-in robot is `TUNED_DWA`, pasted from
the search output committed under `results/dwa_tuning/` (a test checks they agree).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError
from cenav.expert.dwa import DWAParams

if TYPE_CHECKING:
    from cenav.eval.suite import Suite, SuiteSpec
    from cenav.reporting import Reporter

__all__ = [
    "DWA_SAFETY_MARGIN",
    "TUNED_DWA",
    "DWATuning",
    "dwa_params_for",
    "tune_dwa",
    "tuning_grid",
    "tuning_suite_spec",
]

# [m] default margin of a robot without a searched tuning (and of the grid's centre).
DWA_SAFETY_MARGIN = 0.1


@dataclass(frozen=True)
class DWATuning:
    """How DWA is fitted to one robot (see module docstring).

    Attributes:
        safety_margin: added to the robot radius [m].
        speed_cap: cap on |vx| and |vy| [m/s] (None: the robot's own limits).
        motion_model: rollouts with the controller's latency and lag (True) or at constant
            commanded velocity (False, the paper's expert DWA).
        controller_accel: window from the controller's acceleration limits (True) or
            Table tab:dwa_params (False).
    """

    safety_margin: float = DWA_SAFETY_MARGIN  # [m]
    speed_cap: float | None = None  # [m/s]
    motion_model: bool = True
    controller_accel: bool = True

    def label(self) -> str:
        """Short human-readable form, e.g. "margin 0.10 m, cap 1.2 m/s, model"."""
        cap = "no cap" if self.speed_cap is None else f"cap {self.speed_cap:.1f} m/s"
        model = "model" if self.motion_model else "no model"
        window = "robot accel" if self.controller_accel else "table accel"
        return f"margin {self.safety_margin:.2f} m, {cap}, {model}, {window}"


# Chosen by `tune_dwa` on the tuning forests (results/dwa_tuning/<robot>.json; the test
# tests/expert/test_dwa_tuning.py checks each entry is that file's best row).
TUNED_DWA: dict[str, DWATuning] = {
    "go2": DWATuning(safety_margin=0.15, speed_cap=None, motion_model=True, controller_accel=False),
    "spot": DWATuning(safety_margin=0.05, speed_cap=None, motion_model=True, controller_accel=False),
    # within noise of every other row (2 of 200 episodes): H1's drift defeats DWA (docs/DESIGN.md)
    "h1": DWATuning(safety_margin=0.1, speed_cap=None, motion_model=False, controller_accel=False),
    "magicdog": DWATuning(safety_margin=0.05, speed_cap=1.0, motion_model=True, controller_accel=False),
    # within noise of the default (0.700 vs 0.695): the quadrotor's controller barely lags
    "hummingbird": DWATuning(safety_margin=0.1, speed_cap=None, motion_model=False, controller_accel=True),
}


def dwa_params_for(profile: RobotProfile | None, tuning: DWATuning | None = None) -> DWAParams:
    """DWA "tuned to the robot" (paper §4 Main Results).

    radius = robot radius + `tuning.safety_margin`; with `controller_accel`, accelerations =
    the controller's limits where finite (linear: min over vx, vy, for speeding up and
    slowing down; yaw: vyaw), else Table tab:dwa_params;
    |vx|, |vy| <= `speed_cap`; with `motion_model`, latency and time constants of the
    controller (linear: mean of the vx and vy constants). `tuning` None -> the robot's entry
    of `TUNED_DWA`, else `DWATuning()`. `profile` None -> Table tab:dwa_params as is (the
    0.2 m ideal agent).
    """
    params = DWAParams()
    if profile is None:
        return params
    if tuning is None:
        tuning = TUNED_DWA.get(profile.name, DWATuning())
    c = profile.controller
    acc = c.accel_limit
    lin = min(acc.vx, acc.vy)
    params = replace(params, robot_radius=profile.radius + tuning.safety_margin)
    if tuning.controller_accel and math.isfinite(lin):
        params = replace(params, max_accel=lin, min_accel=-lin)
    if tuning.controller_accel and math.isfinite(acc.vyaw):
        params = replace(params, max_delta_yaw_rate=acc.vyaw, min_delta_yaw_rate=-acc.vyaw)
    if tuning.speed_cap is not None:
        params = replace(params, max_speed=tuning.speed_cap, min_speed=-tuning.speed_cap)
    if tuning.motion_model:
        params = replace(
            params,
            latency=c.latency,
            response_time=0.5 * (c.time_constant.vx + c.time_constant.vy),
            yaw_response_time=c.time_constant.vyaw,
        )
    return params


def tuning_grid(
    margins: tuple[float, ...] = (0.05, 0.1, 0.15),
    caps: tuple[float | None, ...] = (None, 1.0),
) -> list[DWATuning]:
    """The searched tunings (default 3 + 3 x 2 = 9):
    - references at margin 0.1, no cap: no motion model with the controller's window and
      with the table's window, and the motion model with the controller's window;
    - the motion model with the table's window (a first search, docs/DESIGN.md §3, found
      it better than the controller's window) at every margin x cap."""
    m0 = DWA_SAFETY_MARGIN
    refs = [DWATuning(m0, None, False, True), DWATuning(m0, None, False, False), DWATuning(m0, None, True, True)]
    return refs + [DWATuning(m, c, True, False) for m, c in itertools.product(margins, caps)]


def tuning_suite_spec(pairs_per_level: int = 25, seed: int = 9001) -> SuiteSpec:
    """Held-out tuning forests: the benchmark's generator, size distribution and pair rule
    (`cenav.eval.suite.SUITES["paper"]`) with another name and seed, so the search never
    sees an evaluation world or pair (docs/DESIGN.md §3 "DWA tuned to a robot" says why
    not the N_o = 500 training forests alone: every tuning scores there within noise)."""
    from dataclasses import replace as _replace

    from cenav.eval.suite import SUITES

    return _replace(SUITES["paper"], name="dwa-tune", version=1, pairs_per_level=pairs_per_level, seed=seed)


def tune_dwa(
    robot: str | RobotProfile,
    grid: list[DWATuning] | None = None,
    suite: Suite | None = None,
    seed: int = 0,
    reporter: Reporter | None = None,
) -> dict[str, object]:
    """Evaluate DWA with every tuning of `grid` on the tuning forests (`tuning_suite_spec`
    unless `suite` is given) and pick the best: highest mSR; ties: higher mSPL, then the
    earlier grid entry.

    Returns:
        {"robot", "suite", "suite_version", "suite_checksum", "pairs", "seed", "rows":
        [{"tuning", "label", "sr" (per level), "msr", "mspl", "collisions", "timeouts"}...],
        "best": tuning dict}.
    """
    from cenav.embodiments.profiles import resolve_profile
    from cenav.eval.runner import evaluate
    from cenav.eval.suite import generate_suite
    from cenav.expert.dwa import DWAPolicy
    from cenav.reporting import NullReporter

    reporter = reporter or NullReporter()
    profile = resolve_profile(robot)
    if profile is None:
        raise ConfigError("tune_dwa needs a robot profile, not the ideal agent (it has no controller to tune to)")
    grid = grid or tuning_grid()
    suite = suite or generate_suite(tuning_suite_spec())
    rows = []
    for i, tuning in enumerate(grid):  # a few dozen configurations, each a batched evaluation
        policy = DWAPolicy(dwa_params_for(profile, tuning), profile.limits)
        report = evaluate(policy, profile, suite, seed=seed, keep_trajectories=False)
        rows.append({
            "tuning": asdict(tuning), "label": tuning.label(),
            "sr": [lv.sr for lv in report.levels], "msr": report.metrics["msr"],
            "mspl": report.metrics["mspl"],
            "collisions": sum(lv.collisions for lv in report.levels),
            "timeouts": sum(lv.timeouts for lv in report.levels),
        })
        reporter.progress((i + 1) / len(grid), f"{tuning.label()}: mSR {report.metrics['msr']:.3f}")
    best = max(range(len(rows)), key=lambda j: (rows[j]["msr"], rows[j]["mspl"], -j))
    return {
        "robot": profile.name, "suite": suite.name, "suite_version": suite.version,
        "suite_checksum": suite.checksum, "pairs": suite.num_pairs, "seed": seed,
        "rows": rows, "best": rows[best]["tuning"],
    }
