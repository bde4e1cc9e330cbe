"""CircularConv1d: a strided 1-D convolution over a 360° scan, with wrap-around padding.

Two exact evaluations of the same map (docs/DESIGN.md §5, "Training throughput"):

- direct: `circular_pad` then `torch.nn.functional.conv1d`;
- circulant: the convolution is linear in x, y = x W + b, with W (C_in L, C_out L_out) the
  convolution's banded circulant matrix, W[(c, l), (o, j)] = Σ_k w[o, c, k] 1[l = s j + k − p mod L].
  One GEMM replaces the convolution and its backward. It costs ~11× the multiply-adds of
  the encoder's convolutions, which bf16 matrix tiles (AMX) execute faster than oneDNN's
  small-channel convolutions; without them it is slower, so it is used only with AMX, for
  a bf16 batch of at least `MATMUL_MIN_BATCH` rows.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from cenav.models.precision import amx_available

__all__ = ["MATMUL_MIN_BATCH", "CircularConv1d", "circular_pad"]

MATMUL_MIN_BATCH = 256  # rows; below it building W costs more than the convolution saves

_AMX = amx_available()


def circular_pad(x: Tensor, pad: int) -> Tensor:
    """Wrap the last axis: (N, C, L) -> (N, C, L + 2 pad), x[..., L-pad:] ⊕ x ⊕ x[..., :pad].

    The same values as ``nn.Conv1d(padding_mode="circular")``, built by one `torch.cat`
    whose backward is a slice of the gradient (torch's mode writes the wrap by in-place
    slice copies, ~30 % of a PPO update's time on the 2-core machine).
    """
    if pad == 0:
        return x
    return torch.cat([x[..., -pad:], x, x[..., :pad]], dim=-1)


def _bf16(x: Tensor) -> bool:
    """Whether x is, or will be computed in, bf16 on the CPU (bf16 autocast)."""
    if x.dtype == torch.bfloat16:
        return True
    return torch.is_autocast_enabled("cpu") and torch.get_autocast_dtype("cpu") == torch.bfloat16


class CircularConv1d(nn.Conv1d):
    """(N, C_in, L) -> (N, C_out, L_out): conv with kernel K, stride s, circular padding K // 2.

    Its parameters are an `nn.Conv1d`'s (weight (C_out, C_in, K), bias (C_out,)), so
    checkpoints of ``nn.Conv1d(..., padding=K // 2, padding_mode="circular")`` load
    unchanged; L_out = (L + 2 (K // 2) − K) // s + 1.

    Args:
        in_channels, out_channels, kernel_size, stride: as `nn.Conv1d`.
        length: L, the input length the circulant map is built for [samples].
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int, length: int) -> None:
        super().__init__(in_channels, out_channels, kernel_size, stride=stride)
        self.wrap = kernel_size // 2
        self.length = length
        self.out_length = (length + 2 * self.wrap - kernel_size) // stride + 1
        j = torch.arange(self.out_length)
        k = torch.arange(kernel_size)
        src = (stride * j[:, None] + k[None, :] - self.wrap) % length  # (L_out, K): input index of tap k
        band = torch.zeros(kernel_size, length, self.out_length)  # band[k, l, j] = 1[l = s j + k − p mod L]
        band[k[None, :].expand_as(src), src, j[:, None].expand_as(src)] = 1.0
        self.register_buffer("band", band, persistent=False)

    def direct(self, x: Tensor) -> Tensor:
        """(N, C_in, L) -> (N, C_out, L_out) by `circular_pad` and `F.conv1d`."""
        return F.conv1d(circular_pad(x, self.wrap), self.weight, self.bias, self.stride)

    def circulant(self, x: Tensor) -> Tensor:
        """(N, C_in, L) -> (N, C_out, L_out) as x.flatten(1) @ W + b (module docstring)."""
        n = x.shape[0]
        w = torch.einsum("oik,klj->iloj", self.weight, self.band.to(self.weight.dtype))
        w = w.reshape(self.in_channels * self.length, self.out_channels * self.out_length)
        bias = self.bias.repeat_interleave(self.out_length)  # (C_out L_out,), o-major like w's columns
        return torch.addmm(bias, x.reshape(n, -1), w).view(n, self.out_channels, self.out_length)

    def forward(self, x: Tensor) -> Tensor:
        """Convolve x (N, C_in, L) -> (N, C_out, L_out): `circulant` with AMX for a bf16
        batch of ≥ `MATMUL_MIN_BATCH` rows, else `direct` (the same numbers)."""
        if _AMX and x.shape[0] >= MATMUL_MIN_BATCH and x.shape[-1] == self.length and _bf16(x):
            return self.circulant(x)
        return self.direct(x)
