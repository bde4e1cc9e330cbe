"""Episode time limit of an evaluation episode (docs/DESIGN.md §3 "Time limit"; the paper is silent).

Rule: a slow robot, moving at half its top forward speed along the shortest path, arrives in
time with a fixed margin for turning on the spot and detours:

    T_max,i = ℓ_i / (0.5 · v_max,x) + 20 s

e.g. Go2-like v_max,x = 1.5 m/s on ℓ = 15 m: 15 / 0.75 + 20 = 40 s (400 control steps).
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["SLOW_FRACTION", "TIME_MARGIN", "episode_steps", "episode_time_limit"]

SLOW_FRACTION = 0.5  # [-] "slow robot" = this fraction of the top forward speed
TIME_MARGIN = 20.0  # [s] added to every episode


def episode_time_limit(shortest: Tensor, max_forward_speed: float) -> Tensor:
    """T_max,i = ℓ_i / (SLOW_FRACTION · v_max,x) + TIME_MARGIN [s].

    Args:
        shortest: (E,) ℓ_i [m] (finite).
        max_forward_speed: v_max,x of the robot [m/s] (> 0).
    Returns:
        (E,) time limits [s].
    """
    if not max_forward_speed > 0:
        raise ValueError(f"max_forward_speed must be > 0, got {max_forward_speed}")
    return shortest / (SLOW_FRACTION * max_forward_speed) + TIME_MARGIN


def episode_steps(shortest: Tensor, max_forward_speed: float, dt: float) -> Tensor:
    """Step budget ceil(T_max,i / dt) per episode: (E,) long."""
    t = episode_time_limit(shortest, max_forward_speed)
    return torch.ceil(t / dt - 1e-6).long().clamp_min(1)

