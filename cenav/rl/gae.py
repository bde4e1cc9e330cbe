"""Generalised advantage estimation (Schulman et al. 2016) over a batched rollout.

References: Schulman et al., "High-Dimensional Continuous Control Using Generalized
Advantage Estimation", ICLR 2016, eq. 16.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["compute_gae", "normalize_advantages"]


def compute_gae(
    rewards: Tensor,
    values: Tensor,
    dones: Tensor,
    last_values: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """Advantages and returns of a rollout.

    delta_t = r_t + gamma * V(s_{t+1}) * (1 - done_t) - V(s_t)
    A_t = delta_t + gamma * lam * (1 - done_t) * A_{t+1};  R_t = A_t + V(s_t).

    Time-outs are handled by the caller, who adds gamma * V(s_T) to r_t of a truncated step
    (bootstrapping, as rsl_rl does) and marks it done.

    Args:
        rewards: (T, E) float32.
        values: (T, E) V(s_t) from the rollout.
        dones: (T, E) bool/float, episode ended at step t (after acting).
        last_values: (E,) V(s_T) of the observation after the last step.
        gamma: discount; lam: GAE lambda.

    Returns:
        (advantages (T, E), returns (T, E)).
    """
    num_steps = rewards.shape[0]
    not_done = 1.0 - dones.to(rewards.dtype)
    advantages = torch.zeros_like(rewards)
    next_advantage = torch.zeros_like(last_values)
    next_value = last_values
    for t in reversed(range(num_steps)):  # loop over time, batched over envs
        delta = rewards[t] + gamma * next_value * not_done[t] - values[t]
        next_advantage = delta + gamma * lam * not_done[t] * next_advantage
        advantages[t] = next_advantage
        next_value = values[t]
    return advantages, advantages + values


def normalize_advantages(advantages: Tensor, eps: float = 1e-8) -> Tensor:
    """(A - mean(A)) / (std(A) + eps) over the whole batch (any shape)."""
    return (advantages - advantages.mean()) / (advantages.std() + eps)
