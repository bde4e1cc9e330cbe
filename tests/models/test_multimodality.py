"""On a two-mode target the flow keeps both modes; regression averages them (paper §3.3.2)."""

from __future__ import annotations

import torch

from cenav.models.encoder import EncoderParams
from cenav.models.expert import ExpertBatch
from cenav.models.regression import RegressionExpert, RegressionParams
from cenav.models.velflow import VelFlow, VelFlowParams

ENC = EncoderParams(channels=(4, 4, 4), hidden=32, embed_dim=32)


def _batch(n: int, g: torch.Generator) -> ExpertBatch:
    """flag = state[:, 0] in {0, 1}; flag 1: vy = +-1 (equal odds), flag 0: vy = 0; vx = 1."""
    flag = torch.randint(0, 2, (n,), generator=g).float()
    sign = torch.randint(0, 2, (n,), generator=g).float() * 2 - 1
    state = torch.zeros(n, 7)
    state[:, 0] = flag
    action = torch.stack([torch.ones(n), flag * sign, torch.zeros(n)], dim=1)
    return ExpertBatch(scan=torch.full((n, 144), 4.0), state=state, action=action)


def _train(model: torch.nn.Module, steps: int, lr: float) -> None:
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    for _ in range(steps):
        loss = model.loss(_batch(128, g))
        opt.zero_grad()
        loss.backward()
        opt.step()


def _flag_obs(flag: float, e: int) -> tuple[torch.Tensor, torch.Tensor]:
    state = torch.zeros(e, 7)
    state[:, 0] = flag
    return torch.full((e, 144), 4.0), state


def test_flow_puts_mass_on_both_modes_and_regression_lands_between() -> None:
    torch.set_num_threads(1)
    flow = VelFlow(VelFlowParams(num_layers=6, hidden=64, encoder=ENC))
    _train(flow, steps=300, lr=3e-3)
    reg = RegressionExpert(RegressionParams(hidden=64, depth=2, encoder=ENC))
    _train(reg, steps=150, lr=3e-3)
    with torch.no_grad():
        vy = flow.sample(*_flag_obs(1.0, 1), n=512, generator=torch.Generator().manual_seed(1))[0, :, 1]
        vy0 = flow.sample(*_flag_obs(0.0, 1), n=512, generator=torch.Generator().manual_seed(1))[0, :, 1]
        reg_vy = reg.sample(*_flag_obs(1.0, 1))[0, 0, 1]
    left, right = (vy > 0.5).float().mean(), (vy < -0.5).float().mean()
    assert left >= 0.25 and right >= 0.25, (left, right)
    assert (vy0.abs() < 0.3).float().mean() > 0.8  # flag 0: one mode at vy = 0
    assert abs(float(reg_vy)) < 0.3  # the MSE optimum averages the two detours
