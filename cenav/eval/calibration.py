"""Calibration of the benchmark worlds (docs/DESIGN.md §3 "World"): which obstacle-size
distribution and which reading of the paper's l make our DWA on Go2 land on the paper's DWA
row (Table tab:main_results: mSR 0.64) with every pair passable for a 0.35 m disc.

For each candidate world distribution a trial suite (the paper's layout, its own seed, few
pairs per level) is generated and measured:
- the passable fraction of *candidate* pairs (far apart, endpoints clear, before the
  passability filter) for discs of 0.25 / 0.30 / 0.35 m, per level;
- DWA's SR per level on the ideal agent (Table tab:dwa_params, untuned) and on Go2 with the
  DWA tuned to it (`cenav.expert.dwa_tuning`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from cenav.eval.suite import (
    SUITES,
    Suite,
    SuiteSpec,
    candidate_pairs,
    generate_suite,
    passable,
    suite_worlds,
)
from cenav.reporting import NullReporter, Reporter
from cenav.world.forest import V1_FOREST, ForestParams, forest_side

__all__ = ["CANDIDATES", "PASSABILITY_RADII", "WorldCandidate", "calibrate", "suite_passability"]

PASSABILITY_RADII = (0.25, 0.30, 0.35)  # [m] go2/magicdog/h1, spot, widest + 0.05


@dataclass(frozen=True)
class WorldCandidate:
    """One world distribution tried by the calibration.

    Attributes:
        name: label in the table.
        reading: "side" (l is the square's side) or "half-extent" (NavRL: l is half of it).
        forest: obstacle sides.
    """

    name: str
    reading: str
    forest: ForestParams

    @property
    def size(self) -> float:
        """Side of the evaluation square [m] for the paper's l = 20 m."""
        return 20.0 if self.reading == "side" else forest_side(20.0)


CANDIDATES: tuple[WorldCandidate, ...] = (  # in the order tried (docs/DESIGN.md §3 table)
    WorldCandidate("v1: side, U[0.2, 0.6]", "side", V1_FOREST),
    WorldCandidate("a: side, U[0.08, 0.16]", "side", ForestParams(0.08, 0.16)),
    WorldCandidate("b: half-extent, NavRL U[0.4, 1.1]", "half-extent", ForestParams(0.4, 1.1)),
    WorldCandidate("b: NavRL x 0.5, U[0.2, 0.55]", "half-extent", ForestParams(0.2, 0.55)),
    WorldCandidate("b: NavRL x 0.7, U[0.28, 0.77]", "half-extent", ForestParams(0.28, 0.77)),
    WorldCandidate("b: NavRL x 0.75, U[0.3, 0.825]", "half-extent", ForestParams(0.3, 0.825)),
    WorldCandidate("b: NavRL x 0.6, U[0.24, 0.66] (suite v2)", "half-extent", ForestParams(0.24, 0.66)),
)


def suite_passability(suite: Suite, radii: tuple[float, ...] = PASSABILITY_RADII) -> dict[float, list[float]]:
    """Fraction of the suite's own pairs that are passable for each radius, per level:
    {radius: [fraction of level 0, ...]}."""
    world = suite.world()
    out: dict[float, list[float]] = {}
    for r in radii:  # a few radii x levels, each one raster
        fr = []
        for w in range(len(suite.levels)):
            sel = suite.level == w
            ok = passable(world, w, suite.start[sel], suite.goal[sel], r)
            fr.append(float(ok.mean()) if ok.size else float("nan"))
        out[r] = fr
    return out


def candidate_passability(spec: SuiteSpec, draws: int = 4096, seed: int = 0) -> dict[float, list[float]]:
    """Passable fraction of random candidate pairs (`candidate_pairs`: far apart, endpoints
    clear, no passability filter) in the spec's worlds, per radius and level."""
    world = suite_worlds(spec)
    out: dict[float, list[float]] = {r: [] for r in PASSABILITY_RADII}
    for w in range(len(spec.levels)):
        pts = candidate_pairs(world, w, spec, np.random.default_rng([seed, w]), draws)
        for r in PASSABILITY_RADII:
            ok = passable(world, w, pts[:, 0], pts[:, 1], r)
            out[r].append(float(ok.mean()) if ok.size else 0.0)
    return out


def calibrate(
    candidates: tuple[WorldCandidate, ...] = CANDIDATES,
    pairs_per_level: int = 25,
    seed: int = 4242,
    reporter: Reporter | None = None,
) -> dict[str, object]:
    """Measure every candidate (module docstring). Returns a JSON-ready dict with one row per
    candidate: passability per radius and level, DWA SR per level for "ideal" and "go2"."""
    from cenav.embodiments.profiles import get_profile
    from cenav.eval.runner import evaluate
    from cenav.expert.dwa import DWAPolicy
    from cenav.expert.dwa_tuning import TUNED_DWA, dwa_params_for

    reporter = reporter or NullReporter()
    go2 = get_profile("go2")
    rows = []
    base = SUITES["paper"]
    for i, cand in enumerate(candidates):  # a handful of distributions
        spec = replace(base, name="calibration", version=1, size=cand.size, forest=cand.forest,
                       pairs_per_level=pairs_per_level, seed=seed)
        row: dict[str, object] = {
            "name": cand.name, "reading": cand.reading, "size_m": cand.size,
            "forest": asdict(cand.forest), "levels": list(spec.levels),
            "candidate_passable": {f"{r:.2f}": v for r, v in candidate_passability(spec).items()},
        }
        try:
            suite = generate_suite(spec)
        except Exception as exc:  # a distribution with too few passable pairs at some level
            row["error"] = str(exc)
            rows.append(row)
            continue
        for robot, policy in (
            ("ideal", DWAPolicy(dwa_params_for(None))),
            ("go2", DWAPolicy(dwa_params_for(go2), go2.limits)),
        ):
            report = evaluate(policy, robot, suite, keep_trajectories=False)
            row[f"dwa_{robot}"] = {
                "sr": [lv.sr for lv in report.levels], "msr": report.metrics["msr"],
                "mspl": report.metrics["mspl"],
                "collisions": [lv.collisions for lv in report.levels],
            }
        rows.append(row)
        reporter.progress((i + 1) / len(candidates), cand.name)
    return {
        "pairs_per_level": pairs_per_level, "seed": seed,
        "go2_dwa_tuning": asdict(TUNED_DWA.get("go2")) if "go2" in TUNED_DWA else None,
        "rows": rows,
    }
