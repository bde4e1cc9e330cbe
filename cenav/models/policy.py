"""ExpertPolicy: a stage-1 expert driven directly ("GE-only", Table tab:ablation_results).

Importing this module registers, in `cenav.eval.policies`, the names "velflow",
"regression", "diffusion" (trained checkpoints at `default_expert_path(kind)`), the Table 2
imitation baselines "bc" and "dp" (per robot: `baseline_expert_paths(baseline, robot)`), and a
loader for any expert checkpoint path.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from torch import Tensor, nn

from cenav.errors import ConfigError, NotBuiltError
from cenav.models.checkpoint import load_expert, load_expert_file
from cenav.models.expert import EXPERT_KINDS
from cenav.sim.observation import Observation

__all__ = [
    "BASELINE_NAMES",
    "ExpertPolicy",
    "baseline_expert_paths",
    "default_expert_path",
    "register_expert_policies",
]

# Table 2 imitation baselines (architectures: cenav.expert.pretrain.BASELINES)
BASELINE_NAMES = ("bc", "dp")


def default_expert_path(kind: str) -> Path:
    """Where the named policy `kind` looks for its checkpoint:
    $CENAV_EXPERTS/<kind>.pt (default runs/experts/<kind>.pt)."""
    return Path(os.environ.get("CENAV_EXPERTS", "runs/experts")) / f"{kind}.pt"


def baseline_expert_paths(baseline: str, robot: str) -> tuple[Path, Path]:
    """Where the named policy `baseline` ("bc" | "dp") for `robot` looks, in order:
    $CENAV_EXPERTS/<baseline>-<robot>.pt, then the pretrain folder
    $CENAV_EXPERTS/<baseline>-<robot>/expert.pt (default $CENAV_EXPERTS = runs/experts)."""
    file = default_expert_path(f"{baseline}-{robot}")
    return file, file.with_suffix("") / "expert.pt"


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


def _named(kind: str):
    def factory(robot: object, device: str) -> ExpertPolicy:
        path = default_expert_path(kind)
        if not path.exists():
            raise NotBuiltError(
                f"no trained {kind} expert at {path}; run `cenav-cli pretrain --expert {kind}` "
                f"and copy its expert.pt there (or pass the checkpoint path as the policy)"
            )
        return ExpertPolicy(load_expert(path, expect_kind=kind, device=device), device)

    return factory


def _baseline(baseline: str):
    def factory(profile: object, device: str) -> ExpertPolicy:
        from cenav.expert.pretrain import BASELINES  # heavy (worlds, DWA): only when asked

        robot = "ideal" if profile is None else str(profile.name)  # type: ignore[attr-defined]
        paths = baseline_expert_paths(baseline, robot)
        path = next((p for p in paths if p.is_file()), None)
        if path is None:
            raise ConfigError(
                f"no trained {baseline} baseline for robot {robot!r} at {paths[0]} or {paths[1]}; "
                f"create it with `cenav-cli pretrain --baseline {baseline} --robot {robot} "
                f"--preset quick --out {paths[1].parent}` (or pass a checkpoint path as the policy)"
            )
        extra = load_expert_file(path).get("extra", {})
        trained_for = extra.get("robot") if isinstance(extra, dict) else None
        if trained_for is not None and trained_for != robot:
            raise ConfigError(
                f"{path} is a {baseline} baseline trained for robot {trained_for!r}, not {robot!r}"
            )
        expert = load_expert(path, expect_kind=BASELINES[baseline], device=device)
        return ExpertPolicy(expert, device)

    return factory


def _loader(path: Path, robot: object, device: str) -> ExpertPolicy | None:
    """An ExpertPolicy if `path` is an expert checkpoint (a file or a pretrain folder)."""
    if path.is_dir():
        path = path / "expert.pt"
    if not path.is_file():
        return None
    try:
        payload = load_expert_file(path)
    except ConfigError:
        return None
    if payload.get("kind") not in EXPERT_KINDS:
        return None
    return ExpertPolicy(load_expert(path, device=device), device)


def register_expert_policies() -> None:
    """Register the three expert names, the bc / dp baselines and the checkpoint loader in
    cenav.eval.policies."""
    from cenav.eval.policies import CHECKPOINT_LOADERS, register_checkpoint_loader, register_policy

    for kind in EXPERT_KINDS:
        register_policy(kind, _named(kind))
    for baseline in BASELINE_NAMES:
        register_policy(baseline, _baseline(baseline))
    if _loader not in CHECKPOINT_LOADERS:
        register_checkpoint_loader(_loader)


register_expert_policies()
