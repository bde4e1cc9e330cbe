"""VelFlow: conditional RealNVP over the body-velocity command (paper §3.3.2, eq:nll)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from cenav.models.encoder import EncoderParams, StateEncoder
from cenav.models.expert import ExpertBatch, action_scale

__all__ = ["SAMPLE_TEMPERATURE", "AffineCoupling", "VelFlow", "VelFlowParams", "coupling_masks"]

ACTION_DIM = 3
# Base-noise temperature of every VelFlow sample (GE-only and v_ref): docs/DESIGN.md §3
# "Sampling the expert" gives the measurement behind the value.
SAMPLE_TEMPERATURE = 1.0


def coupling_masks(num_layers: int) -> Tensor:
    """(L, 3) bool masks, true on the dims a coupling layer leaves unchanged.

    Cycle of 6 over the 3 action dims: transform {vx}, {vy, vyaw}, {vy}, {vx, vyaw},
    {vyaw}, {vx, vy}; so each dim is transformed conditioned on every other dim.
    """
    cycle = torch.tensor(
        [[0, 1, 1], [1, 0, 0], [1, 0, 1], [0, 1, 0], [1, 1, 0], [0, 0, 1]], dtype=torch.bool
    )
    return cycle[torch.arange(num_layers) % len(cycle)]


@dataclass(frozen=True)
class VelFlowParams:
    """VelFlow architecture and training noise.

    Attributes:
        num_layers: affine coupling layers (paper §3.3.2: 12).
        hidden: conditioner hidden width (paper §3.3.2: 512).
        scale_bound: |log-scale| of one coupling is bounded by this via tanh (stability).
        dequant: half-width of the uniform training noise added to the (gridded) DWA
            actions (vx [m/s], vy [m/s], vyaw [rad/s]) = half the DWA sampling resolution
            (0.1 m/s, 0.17 rad/s, Table tab:dwa_params), so the NLL of grid data is finite.
        encoder: state encoder architecture.
    """

    num_layers: int = 12  # paper §3.3.2
    hidden: int = 512  # paper §3.3.2
    scale_bound: float = 3.0
    dequant: tuple[float, float, float] = (0.05, 0.05, 0.085)
    encoder: EncoderParams = field(default_factory=EncoderParams)


class AffineCoupling(nn.Module):
    """One conditional affine coupling layer (RealNVP, Dinh et al. 2017).

    With mask m (dims kept) and conditioner (s, t) = g(m*x, h):
        y = m*x + (1-m)*(x*exp(s) + t),   s = b*tanh(s_raw)  (|s| < b)
        log|det dy/dx| = sum_d (1-m_d) s_d
    The conditioner's first layer acts on the context through a projection computed once
    per environment by `VelFlow` (`ctx`, (E, hidden)); `ctx` may broadcast over samples.

    References: Dinh, Sohl-Dickstein, Bengio, "Density estimation using Real NVP", 2017.
    """

    def __init__(self, mask: Tensor, hidden: int, scale_bound: float) -> None:
        super().__init__()
        self.register_buffer("mask", mask.float(), persistent=False)
        # (1 - m) for (t, s): zero shift and log-scale on the kept dims
        self.register_buffer("free2", (1.0 - mask.float()).repeat(2), persistent=False)
        self.scale_bound = scale_bound
        self.inp = nn.Linear(ACTION_DIM, hidden, bias=False)
        self.hidden = nn.Linear(hidden, hidden)
        self.out = nn.Linear(hidden, 2 * ACTION_DIM)
        nn.init.zeros_(self.out.weight)  # identity transform at initialisation
        nn.init.zeros_(self.out.bias)

    def _shift_log_scale(self, x: Tensor, ctx: Tensor) -> tuple[Tensor, Tensor]:
        """Shift t and bounded log-scale s, both (..., 3), zero on the kept dims.

        g(x, c) = W_o silu(W_1 silu(W_i (m*x) + c) + b_1) + b_o; functional calls (no
        module dispatch) keep a batch-1 sample cheap (`cenav-cli bench expert`).
        """
        xm = x * self.mask
        if ctx.shape[:-1] == x.shape[:-1]:  # one context row per x row: W_i (m*x) + c in one GEMM
            pre = torch.addmm(ctx.reshape(-1, ctx.shape[-1]), xm.reshape(-1, xm.shape[-1]), self.inp.weight.t())
            pre = pre.view(*x.shape[:-1], -1)
        else:  # c broadcast over the samples of an env
            pre = F.linear(xm, self.inp.weight) + ctx
        hid = F.silu(pre)
        hid = F.silu(F.linear(hid, self.hidden.weight, self.hidden.bias))
        # the affine update and log-det stay in float32 under bf16 autocast
        out = F.linear(hid, self.out.weight, self.out.bias).to(x.dtype) * self.free2
        t, s_raw = out.chunk(2, dim=-1)
        return t, self.scale_bound * torch.tanh(s_raw)

    def forward(self, x: Tensor, ctx: Tensor) -> Tensor:
        """y = f(x; ctx), (..., 3)."""
        t, s = self._shift_log_scale(x, ctx)
        return x * torch.exp(s) + t

    def inverse(self, y: Tensor, ctx: Tensor) -> Tensor:
        """x = f^{-1}(y; ctx) = (y - t) * exp(-s) on the free dims (t, s from the kept dims)."""
        t, s = self._shift_log_scale(y, ctx)  # kept dims of y equal those of x
        return (y - t) * torch.exp(-s)

    def log_abs_det_jacobian(self, x: Tensor, y: Tensor, ctx: Tensor) -> Tensor:
        """log|det df/dx| (...,) at x."""
        _, s = self._shift_log_scale(x, ctx)
        return s.sum(-1)

    def call_and_ladj(self, x: Tensor, ctx: Tensor) -> tuple[Tensor, Tensor]:
        """(f(x), log|det df/dx|) in one conditioner pass."""
        t, s = self._shift_log_scale(x, ctx)
        return x * torch.exp(s) + t, s.sum(-1)


class VelFlow(nn.Module):
    """Conditional normalising flow p(x | s) over the command x = (vx, vy, vyaw).

    The data side is the normalised action u = x / (1.5, 1.5, 1.57); the transform
    z = f(u; h) (composition of `num_layers` couplings, h = StateEncoder(scan, state))
    maps it to a standard Gaussian base:
        log p(x|s) = log N(f(u; h); 0, I) + log|det df/du| - sum_d log(scale_d)
    Sampling draws z ~ N(0, I) and inverts f in one pass; results are clipped to the limits.

    References: paper §3.3.2 "VelFlow Design", eq. eq:nll.
    """

    kind = "velflow"

    def __init__(self, params: VelFlowParams = VelFlowParams()) -> None:
        super().__init__()
        self.params = params
        self.encoder = StateEncoder(params.encoder)
        # one projection of the embedding feeds the first layer of every conditioner
        self.context = nn.Linear(self.encoder.embed_dim, params.num_layers * params.hidden)
        self.layers = nn.ModuleList(
            AffineCoupling(m, params.hidden, params.scale_bound)
            for m in coupling_masks(params.num_layers)
        )
        self.temperature = SAMPLE_TEMPERATURE
        self.register_buffer("scale", action_scale(), persistent=False)
        self.register_buffer("dequant", torch.tensor(params.dequant), persistent=False)

    def contexts(self, scan: Tensor, state: Tensor) -> Tensor:
        """Per-layer conditioner contexts (L, E, hidden) of scan (E, 144), state (E, 7)."""
        h = self.encoder(scan, state)
        return self.context(h).view(h.shape[0], self.params.num_layers, -1).transpose(0, 1)

    def to_base(self, u: Tensor, ctx: Tensor) -> tuple[Tensor, Tensor]:
        """z = f(u; ctx) and log|det df/du|: u (E, [n,] 3), ctx (L, E, [1,] hidden)."""
        ladj = torch.zeros(u.shape[:-1], device=u.device, dtype=u.dtype)
        z = u
        for layer, c in zip(self.layers, ctx, strict=True):
            z, la = layer.call_and_ladj(z, c)
            ladj = ladj + la
        return z, ladj

    def from_base(self, z: Tensor, ctx: Tensor) -> Tensor:
        """u = f^{-1}(z; ctx), shapes as in `to_base`."""
        u = z
        for i in reversed(range(len(self.layers))):  # layers L-1 .. 0; ctx[i] is a view, no copy
            u = self.layers[i].inverse(u, ctx[i])
        return u

    def log_prob(self, x: Tensor, scan: Tensor, state: Tensor) -> Tensor:
        """log p(x | scan, state) (E,) for commands x (E, 3) in physical units."""
        ctx = self.contexts(scan, state)
        z, ladj = self.to_base(x.to(self.scale.dtype) / self.scale, ctx)
        log_base = -0.5 * (z.square().sum(-1) + ACTION_DIM * math.log(2.0 * math.pi))
        return log_base + ladj - self.scale.log().sum()

    def sample(
        self,
        scan: Tensor,
        state: Tensor,
        n: int = 1,
        generator: torch.Generator | None = None,
        temperature: float | None = None,
    ) -> Tensor:
        """n commands per env (E, n, 3) in physical units, clipped to the DWA limits.

        z ~ N(0, T^2 I) with T = `temperature` (None: `self.temperature`, the project's
        sampling rule for GE-only and for the refiner's v_ref alike; docs/DESIGN.md §3
        "Sampling the expert"): T < 1 draws from the typical set of the flow's density, the
        usual practice for flows (Kingma & Dhariwal 2018, Glow §5); T = 0 gives f^{-1}(0).
        """
        t = self.temperature if temperature is None else float(temperature)
        ctx = self.contexts(scan, state).unsqueeze(2)  # (L, E, 1, hidden)
        z = t * torch.randn(
            scan.shape[0], n, ACTION_DIM, generator=generator, device=scan.device
        ).to(self.scale.dtype)
        u = self.from_base(z, ctx)
        return (u * self.scale).clamp(-self.scale, self.scale)

    def nll(self, batch: ExpertBatch) -> Tensor:
        """(B,) NLL (eq:nll) of each dequantised action: x + U(-dequant, dequant)."""
        noise = (2.0 * torch.rand_like(batch.action) - 1.0) * self.dequant
        return -self.log_prob(batch.action + noise, batch.scan, batch.state)

    def loss(self, batch: ExpertBatch) -> Tensor:
        """Mean NLL (eq:nll) of the dequantised actions (`nll`)."""
        return self.nll(batch).mean()
