"""StateEncoder: the scan + state embedding that conditions every stage-1 expert (paper §3.3.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from cenav.embodiments.ideal import DWA_LIMITS
from cenav.models.circular_conv import CircularConv1d, circular_pad, silu_circular_pad
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE, STATE_DIM

__all__ = ["EncoderParams", "StateEncoder", "normalise_state"]


@dataclass(frozen=True)
class EncoderParams:
    """Architecture of the state encoder (paper §3.3.2 "State Encoder").

    Attributes:
        channels: output channels of the three circular 1-D convolutions over the scan.
        kernel: convolution kernel size [rays] (5 rays = 12.5 deg).
        strides: stride of each convolution (144 -> 72 -> 36 -> 18 rays).
        hidden: width of the first layer of the two-layer MLP.
        embed_dim: embedding size (paper: 256).
    """

    channels: tuple[int, int, int] = (16, 32, 32)
    kernel: int = 5
    strides: tuple[int, int, int] = (2, 2, 2)
    hidden: int = 256
    embed_dim: int = 256  # paper §3.3.2: 256-D state embedding

    @property
    def scan_features(self) -> int:
        """Flattened CNN feature size: channels[-1] * rays left after the strides."""
        rays = NUM_RAYS
        for s in self.strides:
            rays = math.ceil(rays / s)
        return self.channels[-1] * rays


def normalise_state(state: Tensor) -> Tensor:
    """Scale the 7-D state (E, 7) to O(1) features (E, 7).

    Goal direction kept as is; velocities divided by the expert limits
    (vx/1.5, vy/1.5, vyaw/1.57, Table tab:dwa_params); distance -> log(1 + d).
    """
    scale = torch.tensor(
        [1.0, 1.0, 1.0, 1.0 / DWA_LIMITS.vx, 1.0 / DWA_LIMITS.vy, 1.0 / DWA_LIMITS.vyaw, 1.0],
        dtype=state.dtype,
        device=state.device,
    )
    out = state * scale
    return torch.cat([out[:, :6], torch.log1p(out[:, 6:7].clamp_min(0.0))], dim=1)


class StateEncoder(nn.Module):
    """Three-layer circular 1-D CNN over the scan, concat with the state, two-layer MLP.

    forward(scan (E, 144) [m], state (E, 7)) -> embedding (E, embed_dim).
    The scan is divided by the 4 m range; circular padding makes ray 143 a neighbour of
    ray 0 (the scan covers 360 deg); `CircularConv1d` holds that convolution. The CNN runs
    channels-last (`CircularConv1d.channels_last_padded`, each SiLU written into the next
    layer's padded input by `silu_circular_pad`), the faster layout on both CPUs measured
    (docs/DESIGN.md §5). Its features stay in the (L, C) order; the MLP's first layer reads
    them with its scan columns reordered from `cnn`'s channels-first (C, L) order
    (`_mlp_channels_last`), so checkpoints load unchanged.

    References: paper §3.3.2, "State Encoder".
    """

    def __init__(self, params: EncoderParams = EncoderParams()) -> None:
        super().__init__()
        self.params = params
        layers: list[nn.Module] = []
        c_in, rays = 1, NUM_RAYS
        for c_out, stride in zip(params.channels, params.strides, strict=True):
            conv = CircularConv1d(c_in, c_out, params.kernel, stride, rays)
            layers += [conv, nn.SiLU()]
            c_in, rays = c_out, conv.out_length
        self.cnn = nn.Sequential(*layers)
        self.mlp = nn.Sequential(
            nn.Linear(params.scan_features + STATE_DIM, params.hidden),
            nn.SiLU(),
            nn.Linear(params.hidden, params.embed_dim),
            nn.SiLU(),
        )

    @property
    def embed_dim(self) -> int:
        """Embedding size."""
        return self.params.embed_dim

    def forward(self, scan: Tensor, state: Tensor, channels_last: bool = True) -> Tensor:
        """Embedding (E, embed_dim) of scan (E, 144) [m] and state (E, 7).

        channels_last: the CNN's layout (class docstring); False runs `cnn` channels-first
        and the MLP on the concatenation (the same embedding up to float rounding; tests
        and benchmarks compare the two).
        """
        dtype = self.cnn[0].weight.dtype  # the first layer that reads the inputs
        x = scan.to(dtype) / SCAN_RANGE  # (E, 144)
        s = normalise_state(state.to(dtype))  # (E, 7)
        if not channels_last:
            feat = self.cnn(x.unsqueeze(1)).flatten(1)  # (E, C L): channels-first (E, C, L) flattened
            return self.mlp(torch.cat([feat, s], dim=1))
        convs = list(self.cnn[0::2])
        h = circular_pad(x.unsqueeze(2), convs[0].wrap, dim=1)  # (E, 144 + 2p, 1), channels-last
        for i, conv in enumerate(convs):
            y = conv.channels_last_padded(h)  # (E, L_out, C_out)
            # SiLU (cnn's activation), written straight into the next layer's padded input
            h = silu_circular_pad(y, convs[i + 1].wrap) if i + 1 < len(convs) else F.silu(y)
        return self._mlp_channels_last(h, s)

    def _mlp_channels_last(self, h: Tensor, s: Tensor) -> Tensor:
        """mlp(feat ⊕ s) (E, embed_dim) for the CNN's channels-last output h (E, L, C) and
        the normalised state s (E, 7), without building
        feat = h's (C, L)-ordered flatten or the concatenation:

            W₀ [feat; s] + b₀ = W_h · vec_LC(h) + W_s s + b₀,

        with W_h the scan columns of W₀ reordered from (C, L) to (L, C) (a view-and-copy of
        the (hidden, C L) weight per call). The same map up to float rounding; on a
        6,144-sample bf16 minibatch (2 threads) forward + backward ~15 % faster than the
        transpose and the concatenation of 583-wide rows (docs/DESIGN.md §5)."""
        e, length, channels = h.shape
        first, n_scan = self.mlp[0], channels * length
        w_h = first.weight[:, :n_scan].view(-1, channels, length).transpose(1, 2).reshape(-1, n_scan)
        z = torch.addmm(first.bias, h.reshape(e, n_scan), w_h.t()) + F.linear(s, first.weight[:, n_scan:])
        for layer in self.mlp[1:]:
            z = layer(z)
        return z
