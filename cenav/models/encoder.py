"""StateEncoder: the scan + state embedding that conditions every stage-1 expert (paper §3.3.2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from cenav.embodiments.ideal import DWA_LIMITS
from cenav.models.circular_conv import CircularConv1d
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
    channels-last (`CircularConv1d.channels_last`), the faster layout on both CPUs measured
    (docs/DESIGN.md §5); it gives the features in `cnn`'s channels-first (C, L) order, so
    checkpoints load unchanged.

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
        (the same features up to float rounding; tests and benchmarks compare the two).
        """
        dtype = self.cnn[0].weight.dtype  # the first layer that reads the inputs
        x = scan.to(dtype) / SCAN_RANGE  # (E, 144)
        if channels_last:
            h = x.unsqueeze(2)  # (E, 144, 1), channels-last
            for conv, act in zip(self.cnn[0::2], self.cnn[1::2], strict=True):
                h = act(conv.channels_last(h))  # (E, L_out, C_out)
            feat = h.transpose(1, 2).flatten(1)  # (E, C L), the order of cnn's output
        else:
            feat = self.cnn(x.unsqueeze(1)).flatten(1)  # (E, C L): channels-first (E, C, L) flattened
        return self.mlp(torch.cat([feat, normalise_state(state.to(dtype))], dim=1))
