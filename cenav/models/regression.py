"""Regression expert: the unimodal MLP baseline of the ablation (Table tab:ablation_results)."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import Tensor, nn

from cenav.models.encoder import EncoderParams, StateEncoder
from cenav.models.expert import ExpertBatch, action_scale
from cenav.models.mlp import mlp

__all__ = ["RegressionExpert", "RegressionParams"]


@dataclass(frozen=True)
class RegressionParams:
    """Regression head architecture.

    Attributes:
        hidden: MLP width; 1483 with depth 3 gives VelFlow's parameter count (±10 %,
            "equivalent number of parameters", paper §4.2; checked by the tests).
        depth: hidden layers of the head.
        encoder: state encoder architecture (same as VelFlow's).
    """

    hidden: int = 1483
    depth: int = 3
    encoder: EncoderParams = field(default_factory=EncoderParams)


class RegressionExpert(nn.Module):
    """x_hat = scale * tanh(MLP(StateEncoder(scan, state))), trained by MSE on u = x / scale.

    Deterministic: `sample` repeats the single output n times. Under a bimodal target the
    MSE optimum is the mean of the modes ("disastrous averaging", paper §3.3.2).
    """

    kind = "regression"

    def __init__(self, params: RegressionParams = RegressionParams()) -> None:
        super().__init__()
        self.params = params
        self.encoder = StateEncoder(params.encoder)
        self.head = mlp(self.encoder.embed_dim, params.hidden, params.depth, 3)
        self.register_buffer("scale", action_scale(), persistent=False)

    def predict(self, scan: Tensor, state: Tensor) -> Tensor:
        """Normalised command u (E, 3) in (-1, 1)."""
        return torch.tanh(self.head(self.encoder(scan, state)))

    def sample(self, scan: Tensor, state: Tensor, n: int = 1) -> Tensor:
        """The regression output (E, n, 3) in physical units (the same for all n)."""
        x = self.predict(scan, state) * self.scale
        return x.unsqueeze(1).expand(-1, n, -1)

    def loss(self, batch: ExpertBatch) -> Tensor:
        """MSE between predicted and expert normalised commands: mean ||u_hat - x/scale||^2."""
        u = self.predict(batch.scan, batch.state)
        return (u - batch.action / self.scale).square().sum(-1).mean()
