"""Tiny experts trained in seconds on synthetic two-mode data (turn left / turn right)."""

from __future__ import annotations

import torch
from torch import nn

from cenav.models.encoder import EncoderParams
from cenav.models.expert import ExpertBatch
from cenav.models.regression import RegressionExpert, RegressionParams
from cenav.models.velflow import VelFlow, VelFlowParams

TINY_ENCODER = EncoderParams(channels=(4, 4, 4), hidden=32, embed_dim=32)
# the two modes: forward with a left (+vy, +vyaw) or right (-vy, -vyaw) detour
MODES = torch.tensor([[1.0, 0.8, 0.8], [1.0, -0.8, -0.8]])


def two_mode_batch(n: int, generator: torch.Generator) -> ExpertBatch:
    """n pairs: random scans/states, actions = a random mode + N(0, 0.05^2) noise."""
    scan = 4.0 * torch.rand(n, 144, generator=generator)
    state = torch.randn(n, 7, generator=generator)
    mode = torch.randint(0, 2, (n,), generator=generator)
    action = MODES[mode] + 0.05 * torch.randn(n, 3, generator=generator)
    return ExpertBatch(scan, state, action)


def train_tiny(kind: str, steps: int = 300, seed: int = 0) -> nn.Module:
    """Train a tiny VelFlow or regression expert on the two-mode data (Adam, lr 5e-3)."""
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    if kind == "velflow":
        model: nn.Module = VelFlow(VelFlowParams(num_layers=4, hidden=32, encoder=TINY_ENCODER))
    else:
        model = RegressionExpert(RegressionParams(hidden=32, depth=2, encoder=TINY_ENCODER))
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    for _ in range(steps):
        loss = model.loss(two_mode_batch(256, g))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return model.eval()
