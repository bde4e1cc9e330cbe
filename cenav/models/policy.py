"""ExpertPolicy: a stage-1 expert driven directly ("GE-only", Table tab:ablation_results).

The policy registry (`cenav.eval.policies`) names the factories of this module: the
GE-only policies "velflow", "regression", "diffusion" (trained checkpoints at
`default_expert_path(kind)`), the Table 2 imitation baselines "bc" and "dp" (per robot:
`baseline_expert_paths(baseline, robot)`), and the loader of any expert checkpoint file.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor, nn

from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError, NotBuiltError
from cenav.models.baselines import (
    BASELINE_NAMES,
    BASELINES,
    baseline_expert_paths,
    default_expert_path,
)
from cenav.models.checkpoint import load_expert, load_expert_file
from cenav.sim.observation import Observation

__all__ = [
    "BASELINE_NAMES",
    "ExpertPolicy",
    "baseline_expert_paths",
    "baseline_policy",
    "default_expert_path",
    "expert_checkpoint_policy",
    "named_expert_policy",
    "shipped_expert_policy",
]


class ExpertPolicy:
    """Policy: one expert command per step, sampled from the expert (VelFlow, diffusion)
    or its regression output. Reads only obs.scan and obs.state.

    Args:
        expert: a loaded expert (see `cenav.models.checkpoint.load_expert`).
        device: where the expert runs.
        seed: seed of the policy's own sampling generator (reproducible evaluation).
    """

    def __init__(self, expert: nn.Module, device: str = "cpu", seed: int = 0) -> None:
        self.expert = expert.to(device).eval()
        self.device = device
        self.kind = str(expert.kind)
        self.reseed(seed)

    def reseed(self, seed: int) -> None:
        """Seed the samples: an evaluation with seed s calls this with s (`run_evaluation`),
        so that its seeds vary the expert's samples as well as the plants' noise (GE-only has
        nothing else that varies; a regression expert draws nothing). Seed 0 is the seed
        every evaluation used before 2026-12-21."""
        self.seed = seed
        torch.manual_seed(seed)

    def reset(self, mask: Tensor | None = None) -> None:
        """The expert is memoryless."""

    @torch.no_grad()
    def act(self, obs: Observation) -> Tensor:
        """Commands (E, 3) = one expert sample per env (vx [m/s], vy [m/s], vyaw [rad/s])."""
        scan = obs.scan.to(self.device)
        state = obs.state.to(self.device)
        return self.expert.sample(scan, state, n=1)[:, 0].to(obs.scan.device)


def named_expert_policy(name: str, profile: RobotProfile | None, device: str) -> ExpertPolicy:
    """Registry factory of the GE-only policies "velflow" | "regression" | "diffusion": the
    trained expert at `default_expert_path(name)`, else the shipped General Expert
    "ge-<name>" (`cenav.models.shipped`); NotBuiltError when neither exists."""
    from cenav.models.shipped import find_shipped, load_shipped

    path = default_expert_path(name)
    if path.exists():
        return ExpertPolicy(load_expert(path, expect_kind=name, device=device), device)
    if find_shipped(f"ge-{name}") is not None:
        return ExpertPolicy(load_shipped(f"ge-{name}", device=device), device)
    raise NotBuiltError(
        f"no trained {name} expert at {path} and no shipped ge-{name}; run `cenav-cli "
        f"pretrain --expert {name}` and copy its expert.pt there (or pass the checkpoint path)"
    )


def shipped_expert_policy(name: str, profile: RobotProfile | None, device: str) -> ExpertPolicy:
    """Registry factory of the shipped General Experts "ge-velflow" | "ge-regression" |
    "ge-diffusion" (GE-only, Table tab:ablation_results), "ge-velflow-dagger" (the VelFlow
    fine-tuned on its own relabelled states, docs/DESIGN.md §3 "Relabelled states") and
    "ge-velflow-dagger-states" (the same data, each state weighed once: §3 "Per-state
    weighting"), checksum-verified."""
    from cenav.models.shipped import load_shipped

    return ExpertPolicy(load_shipped(name, device=device), device)


def baseline_policy(name: str, profile: RobotProfile | None, device: str) -> ExpertPolicy:
    """Registry factory of the Table 2 baselines "bc" | "dp": the checkpoint trained for
    this robot (`baseline_expert_paths`), refused when it was trained for another robot or
    holds another architecture than `BASELINES[name]`."""
    robot = "ideal" if profile is None else str(profile.name)
    paths = baseline_expert_paths(name, robot)
    path = next((p for p in paths if p.is_file()), None)
    if path is None:
        raise ConfigError(
            f"no trained {name} baseline for robot {robot!r} at {paths[0]} or {paths[1]}; "
            f"create it with `cenav-cli pretrain --baseline {name} --robot {robot} "
            f"--preset quick --out {paths[1].parent}` (or pass a checkpoint path as the policy)"
        )
    extra = load_expert_file(path).get("extra", {})
    trained_for = extra.get("robot") if isinstance(extra, dict) else None
    if trained_for is not None and trained_for != robot:
        raise ConfigError(f"{path} is a {name} baseline trained for robot {trained_for!r}, not {robot!r}")
    return ExpertPolicy(load_expert(path, expect_kind=BASELINES[name], device=device), device)


def expert_checkpoint_policy(path: Path, profile: RobotProfile | None, device: str) -> ExpertPolicy:
    """Registry loader of expert checkpoint files (any of EXPERT_KINDS, the baselines too)."""
    return ExpertPolicy(load_expert(path, device=device), device)
