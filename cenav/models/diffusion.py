"""Diffusion expert: DDPM over the command, sampled by DDIM (ablation, Table tab:ablation_results)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import Tensor, nn

from cenav.models.encoder import EncoderParams, StateEncoder
from cenav.models.expert import ExpertBatch, action_scale
from cenav.models.mlp import mlp

__all__ = ["DiffusionExpert", "DiffusionParams", "cosine_alpha_bar"]


@dataclass(frozen=True)
class DiffusionParams:
    """Diffusion policy (Chi et al. 2023) over the 3-D normalised command.

    Attributes:
        train_steps: DDPM noise levels T.
        sample_steps: DDIM denoising steps at inference (deterministic, eta = 0); the
            cost of one sample is one encoder pass + `sample_steps` denoiser passes.
        time_features: sinusoidal features of the noise level fed to the denoiser.
        hidden: denoiser width; 1475 with depth 3 gives VelFlow's parameter count (±10 %).
        depth: denoiser hidden layers.
        encoder: state encoder architecture (same as VelFlow's).
    """

    train_steps: int = 100
    sample_steps: int = 10
    time_features: int = 32
    hidden: int = 1475
    depth: int = 3
    encoder: EncoderParams = field(default_factory=EncoderParams)


def cosine_alpha_bar(steps: int) -> Tensor:
    """(steps + 1,) cumulative signal level alpha_bar_t of the cosine schedule
    (Nichol & Dhariwal 2021): alpha_bar(t) = cos^2(((t/T) + s) / (1 + s) * pi/2), s = 0.008,
    normalised so alpha_bar_0 = 1 and clipped to >= 1e-4."""
    s = 0.008
    t = torch.linspace(0.0, 1.0, steps + 1, dtype=torch.float64)
    f = torch.cos((t + s) / (1 + s) * math.pi / 2).square()
    return (f / f[0]).clamp_min(1e-4).float()


class DiffusionExpert(nn.Module):
    """eps_theta(u_t, t, h): noise predictor on u = x / scale, conditioned on the embedding.

    Training (DDPM): u_t = sqrt(ab_t) u + sqrt(1 - ab_t) eps, loss ||eps_theta - eps||^2.
    Sampling (DDIM, eta = 0) on `sample_steps` evenly spaced levels t_k:
        u0_hat = (u_t - sqrt(1 - ab_t) eps) / sqrt(ab_t), clipped to [-1, 1]
        u_{t'} = sqrt(ab_t') u0_hat + sqrt(1 - ab_t') eps

    References: Ho et al. 2020 (DDPM); Song et al. 2021 (DDIM); Chi et al. 2023.
    """

    kind = "diffusion"

    def __init__(self, params: DiffusionParams = DiffusionParams()) -> None:
        super().__init__()
        self.params = params
        self.encoder = StateEncoder(params.encoder)
        self.denoiser = mlp(
            self.encoder.embed_dim + 3 + params.time_features, params.hidden, params.depth, 3
        )
        self.register_buffer("scale", action_scale(), persistent=False)
        self.register_buffer("alpha_bar", cosine_alpha_bar(params.train_steps), persistent=False)
        freqs = torch.exp(torch.linspace(0.0, math.log(1000.0), params.time_features // 2))
        self.register_buffer("freqs", freqs, persistent=False)

    def _time_features(self, t: Tensor) -> Tensor:
        """Sinusoidal features (..., time_features) of integer levels t (...,)."""
        arg = (t.float() / self.params.train_steps).unsqueeze(-1) * self.freqs
        return torch.cat([torch.sin(arg), torch.cos(arg)], dim=-1)

    def eps(self, u_t: Tensor, t: Tensor, h: Tensor) -> Tensor:
        """Predicted noise (..., 3) for u_t (..., 3), levels t (...,), embedding h (..., 256)."""
        return self.denoiser(torch.cat([u_t, self._time_features(t), h], dim=-1))

    def loss(self, batch: ExpertBatch) -> Tensor:
        """Denoising loss: mean ||eps_theta(u_t, t, h) - eps||^2, t ~ U{1..T}."""
        u = batch.action / self.scale
        h = self.encoder(batch.scan, batch.state)
        t = torch.randint(1, self.params.train_steps + 1, (u.shape[0],), device=u.device)
        ab = self.alpha_bar[t].unsqueeze(-1)
        noise = torch.randn_like(u)
        u_t = ab.sqrt() * u + (1 - ab).sqrt() * noise
        return (self.eps(u_t, t, h) - noise).square().sum(-1).mean()

    def sample(
        self, scan: Tensor, state: Tensor, n: int = 1, generator: torch.Generator | None = None
    ) -> Tensor:
        """n commands per env (E, n, 3) in physical units by `sample_steps` DDIM steps."""
        h = self.encoder(scan, state).unsqueeze(1).expand(-1, n, -1)
        u = torch.randn(scan.shape[0], n, 3, generator=generator, device=scan.device)
        levels = torch.linspace(
            self.params.train_steps, 0, self.params.sample_steps + 1, device=scan.device
        ).round().long()
        for t, t_next in zip(levels[:-1].tolist(), levels[1:].tolist(), strict=True):
            ab, ab_next = self.alpha_bar[t], self.alpha_bar[t_next]
            eps = self.eps(u, torch.full(u.shape[:-1], t, device=u.device), h)
            u0 = ((u - (1 - ab).sqrt() * eps) / ab.sqrt()).clamp(-1.0, 1.0)
            u = ab_next.sqrt() * u0 + (1 - ab_next).sqrt() * eps
        return u.clamp(-1.0, 1.0) * self.scale
