"""Plain MLP builder and the width that matches a parameter budget (ablation experts)."""

from __future__ import annotations

import math

from torch import nn

__all__ = ["matched_width", "mlp", "mlp_param_count"]


def mlp(in_dim: int, hidden: int, depth: int, out_dim: int) -> nn.Sequential:
    """`depth` hidden SiLU layers of width `hidden`, then a linear output layer."""
    layers: list[nn.Module] = []
    d = in_dim
    for _ in range(depth):
        layers += [nn.Linear(d, hidden), nn.SiLU()]
        d = hidden
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def mlp_param_count(in_dim: int, hidden: int, depth: int, out_dim: int) -> int:
    """Parameters of `mlp(in_dim, hidden, depth, out_dim)`:
    (in+1)H + (depth-1)(H+1)H + (H+1)out."""
    return (in_dim + 1) * hidden + (depth - 1) * (hidden + 1) * hidden + (hidden + 1) * out_dim


def matched_width(budget: int, in_dim: int, depth: int, out_dim: int) -> int:
    """Hidden width H whose `mlp_param_count` is closest to `budget` (solves the quadratic)."""
    a = depth - 1
    b = in_dim + 1 + (depth - 1) + out_dim
    c = out_dim - budget
    h = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a) if a > 0 else -c / b
    return max(1, round(h))
