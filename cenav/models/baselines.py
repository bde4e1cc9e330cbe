"""The Table 2 imitation baselines: each name and the stage-1 expert architecture it trains.

Torch-free: the policy registry, pretraining and the CLI all read this one table.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import MappingProxyType
from typing import Final

__all__ = ["BASELINES", "BASELINE_NAMES", "baseline_checkpoint", "baseline_expert_paths", "default_expert_path"]

# baseline -> expert architecture (paper §4 Main Results: BC = regression MLP, DP = diffusion)
BASELINES: Final = MappingProxyType({"bc": "regression", "dp": "diffusion"})
BASELINE_NAMES: Final[tuple[str, ...]] = tuple(BASELINES)


def default_expert_path(kind: str) -> Path:
    """Where the named policy `kind` looks for its checkpoint:
    $CENAV_EXPERTS/<kind>.pt (default runs/experts/<kind>.pt)."""
    return Path(os.environ.get("CENAV_EXPERTS", "runs/experts")) / f"{kind}.pt"


def baseline_expert_paths(baseline: str, robot: str) -> tuple[Path, Path]:
    """Where the named policy `baseline` ("bc" | "dp") for `robot` looks, in order:
    $CENAV_EXPERTS/<baseline>-<robot>.pt (where a service pretrain job installs it), then
    the pretrain folder $CENAV_EXPERTS/<baseline>-<robot>/expert.pt (default
    $CENAV_EXPERTS = runs/experts)."""
    file = default_expert_path(f"{baseline}-{robot}")
    return file, file.with_suffix("") / "expert.pt"


def baseline_checkpoint(baseline: str, robot: str) -> Path | None:
    """The checkpoint file the named baseline of `robot` loads (the first of
    `baseline_expert_paths` that exists), or None when it has not been trained."""
    return next((p for p in baseline_expert_paths(baseline, robot) if p.is_file()), None)
