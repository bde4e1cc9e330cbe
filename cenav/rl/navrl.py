"""The NavRL baseline's reward (Xu et al. 2025), on the same env, observation and action.

r = w_vel · (v_xy · ĝ) / v_max + w_alive · 1 + w_safety · E_i[log d_i] − w_smooth · ||v_t − v_{t−1}||

velocity towards the goal, +1 per step, log clearance (static-obstacle safety term) and a
velocity-change penalty, all from achieved motion; collision ends the episode (no extra
penalty: the lost +1 per step is the penalty). Reaching the goal also ends the episode but
is treated as a truncation by the runner (value bootstrapped), so the survival bonus does not
teach the agent to avoid the goal.

References: Xu et al., "NavRL: Learning Safe Flight in Dynamic Environments", RA-L 2025
(reward r = λ1 r_vel + λ2 r_ss + λ3 r_ds + λ4 r_smooth + λ5 r_height + 1; the dynamic-
obstacle and height terms do not apply in our static 2-D worlds).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from cenav.embodiments.plant import Plant
from cenav.rl.rewards import RewardFn, RewardInputs, r_safety

__all__ = ["NavRLRewardWeights", "navrl_reward_fn"]


@dataclass(frozen=True)
class NavRLRewardWeights:
    """Weights of the NavRL reward terms (our reading of Xu et al. 2025: unit weights)."""

    velocity: float = 1.0  # r_vel, goal-directed velocity / v_max
    alive: float = 1.0  # the constant +1 per step
    safety: float = 1.0  # r_ss = mean log ray distance
    smooth: float = 1.0  # r_smooth = -||v_t - v_{t-1}|| [m/s]


def navrl_reward_fn(plant: Plant, weights: NavRLRewardWeights = NavRLRewardWeights()) -> RewardFn:
    """A `RewardFn` (see cenav.rl.env) computing the NavRL reward for `plant`."""
    v_max = float(plant.limits.vx)

    def fn(inputs: RewardInputs) -> tuple[dict[str, Tensor], Tensor, Tensor]:
        v = inputs.velocity[:, :2]
        terms = {
            "velocity": weights.velocity * (v * inputs.goal_dir).sum(-1) / v_max,
            "alive": weights.alive * torch.ones_like(inputs.dist),
            "safety": weights.safety * r_safety(inputs.scan),
            "smooth": -weights.smooth * (v - inputs.prev_velocity[:, :2]).norm(dim=-1),
        }
        total = torch.stack(list(terms.values())).sum(0)
        return terms, total, inputs.checkpoint_dist

    return fn
