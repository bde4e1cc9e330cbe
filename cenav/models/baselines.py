"""The Table 2 imitation baselines: each name and the stage-1 expert architecture it trains.

Torch-free: the policy registry, pretraining and the CLI all read this one table.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

__all__ = ["BASELINES", "BASELINE_NAMES"]

# baseline -> expert architecture (paper §4 Main Results: BC = regression MLP, DP = diffusion)
BASELINES: Final = MappingProxyType({"bc": "regression", "dp": "diffusion"})
BASELINE_NAMES: Final[tuple[str, ...]] = tuple(BASELINES)
