"""The names every layer shares: variants, expert kinds, presets, suites, tables, robots, jobs.

The one source of these lists. The method's registries (`cenav.rl.variants`,
`cenav.eval.suite`, ...) are keyed by them, the service derives its request types from them
(`server.schemas`), the dashboard fetches them (`GET /api/vocabulary`) and the CLI builds its
help strings from them; `tests/test_vocabulary.py` checks that all of them agree. Adding a name
is one line here plus its definition in the owning module.

This module imports nothing but the standard library: the service and the browser-facing API
read it without loading torch or numpy.
"""

from __future__ import annotations

from collections.abc import Iterable
from types import MappingProxyType
from typing import Final

__all__ = [
    "BASELINE_POLICIES",
    "ENGINES",
    "EXPERT_KINDS",
    "FINAL_STATES",
    "JOB_KINDS",
    "JOB_STATES",
    "MUJOCO_ROBOTS",
    "POLICIES",
    "PRESETS",
    "ROBOTS",
    "SHIPPED_EXPERTS",
    "SUITES",
    "TABLES",
    "VARIANTS",
    "VARIANT_EXPERT",
    "WEIGHTINGS",
    "as_dict",
    "choices",
]

# stage-1 expert families (paper §3.3, Table tab:ablation_results)
EXPERT_KINDS: Final[tuple[str, ...]] = ("velflow", "regression", "diffusion")

# stage-2 variant -> the kind of stage-1 expert that guides it (None: unguided RL);
# the recipes themselves are in cenav.rl.variants
VARIANT_EXPERT: Final = MappingProxyType({
    "cenav": "velflow",
    "pure-rl": None,
    "regr-rl": "regression",
    "dp-rl": "diffusion",
    "lambda-0.5": "velflow",
    "navrl": None,
})
VARIANTS: Final[tuple[str, ...]] = tuple(VARIANT_EXPERT)

# stage-1 dataset presets (definitions: cenav.expert.generate.PRESETS)
PRESETS: Final[tuple[str, ...]] = ("quick", "paper", "tiny")

# what one epoch of stage-1 training visits once (cenav.expert.dataset.ShardedDataset.batches)
WEIGHTINGS: Final[tuple[str, ...]] = ("pairs", "states")

# built-in benchmark suites (definitions: cenav.eval.suite.SUITES)
SUITES: Final[tuple[str, ...]] = ("paper", "quick", "smoke", "paper-v1", "quick-v1")

# the paper's tables as experiments (server.experiments)
TABLES: Final[tuple[str, ...]] = ("ablation", "main", "cross")

# built-in robot profiles, in the order of Table tab:controller_details
# (definitions: cenav/embodiments/profiles/<name>.yaml)
ROBOTS: Final[tuple[str, ...]] = ("go2", "spot", "magicdog", "h1", "hummingbird")
# robots simulated in MuJoCo physics (definitions: cenav.embodiments.mujoco_plant.mujoco_plant_type)
MUJOCO_ROBOTS: Final[tuple[str, ...]] = ("go2", "hummingbird")
# evaluation engines: the fast reduced-order plants, MuJoCo physics (cenav.eval.runner.ENGINES)
ENGINES: Final[tuple[str, ...]] = ("fast", "mujoco")

# policies an evaluation names without a checkpoint: DWA and the newest expert of each kind
# the General Experts shipped with the project (cenav/models/shipped/manifest.json): one
# per kind, and the VelFlow fine-tuned on its own relabelled states, pair- and state-weighted
# (docs/DESIGN.md §3 "Relabelled states", "Per-state weighting")
SHIPPED_EXPERTS: Final[tuple[str, ...]] = (*(f"ge-{k}" for k in EXPERT_KINDS), "ge-velflow-dagger",
                                           "ge-velflow-dagger-states")
# the Table 2 imitation baselines, trained per robot (cenav.models.baselines)
BASELINE_POLICIES: Final[tuple[str, ...]] = ("bc", "dp")
POLICIES: Final[tuple[str, ...]] = ("dwa", *EXPERT_KINDS, *SHIPPED_EXPERTS, *BASELINE_POLICIES)

# job kinds of the service, and the states a job moves through
JOB_KINDS: Final[tuple[str, ...]] = ("pretrain", "adapt", "evaluate", "experiment", "sysid")
JOB_STATES: Final[tuple[str, ...]] = ("queued", "running", "succeeded", "failed", "cancelled")
FINAL_STATES: Final[tuple[str, ...]] = JOB_STATES[2:]  # a job in one of these never changes again


def choices(names: Iterable[str]) -> str:
    """Names as a help-string alternative, e.g. "paper | quick | smoke"."""
    return " | ".join(names)


def as_dict() -> dict[str, object]:
    """Every list by its plural name (JSON-ready): what `GET /api/vocabulary` returns."""
    return {
        "job_kinds": list(JOB_KINDS),
        "job_states": list(JOB_STATES),
        "final_states": list(FINAL_STATES),
        "variants": list(VARIANTS),
        "variant_experts": dict(VARIANT_EXPERT),
        "expert_kinds": list(EXPERT_KINDS),
        "presets": list(PRESETS),
        "weightings": list(WEIGHTINGS),
        "suites": list(SUITES),
        "tables": list(TABLES),
        "robots": list(ROBOTS),
        "mujoco_robots": list(MUJOCO_ROBOTS),
        "engines": list(ENGINES),
        "policies": list(POLICIES),
        "baselines": list(BASELINE_POLICIES),
    }
