"""CircularConv1d: a strided 1-D convolution over a 360° scan, with wrap-around padding.

Three exact evaluations of the same map (docs/DESIGN.md §5, "Training throughput"):

- direct: `circular_pad` then `torch.nn.functional.conv1d`, channels first (N, C, L);
- channels-last: the same convolution on (N, L, C), the layout in which oneDNN's
  small-channel kernels run ~2× faster forward + backward on an AVX2 CPU: a single input
  channel as one GEMM of the unfolded windows, y[n, j] = Σ_k x[n, s j + k] w[:, 0, k] + b,
  more channels as `conv2d` on the (N, C, 1, L) channels-last view;
- circulant: the convolution is linear in x, y = x W + b, with W (C_in L, C_out L_out) the
  convolution's banded circulant matrix, W[(c, l), (o, j)] = Σ_k w[o, c, k] 1[l = s j + k − p mod L].
  One GEMM replaces the convolution and its backward. It costs ~11× the multiply-adds of
  the encoder's convolutions, which bf16 matrix tiles (AMX) execute faster than oneDNN's
  small-channel convolutions; without them it is slower, so it is used only with AMX, for
  a bf16 batch of at least `MATMUL_MIN_BATCH` rows (`CircularConv1d.takes_circulant`).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from cenav.models.precision import amx_available

__all__ = ["MATMUL_MIN_BATCH", "CircularConv1d", "circular_pad"]

MATMUL_MIN_BATCH = 256  # rows; below it building W costs more than the convolution saves

_AMX = amx_available()


class _CircularPad(torch.autograd.Function):
    """circular_pad with a one-copy backward: g_x = g[p : p + L], g_x[:p] += g[L + p:],
    g_x[L − p:] += g[:p] (along `dim`). Autograd's own backward of the `cat` of three slices
    builds three zero-filled copies of x and adds them (~10 % of the CNN's training step in a
    torch.profiler run on the AVX2 EPYC)."""

    @staticmethod
    def forward(ctx, x: Tensor, pad: int, dim: int) -> Tensor:  # type: ignore[override]
        ctx.pad, ctx.dim = pad, dim
        return torch.cat([x.narrow(dim, x.shape[dim] - pad, pad), x, x.narrow(dim, 0, pad)], dim=dim)

    @staticmethod
    def backward(ctx, g: Tensor) -> tuple[Tensor, None, None]:  # type: ignore[override]
        p, d = ctx.pad, ctx.dim
        length = g.shape[d] - 2 * p
        gx = g.narrow(d, p, length).clone()
        gx.narrow(d, 0, p).add_(g.narrow(d, length + p, p))
        gx.narrow(d, length - p, p).add_(g.narrow(d, 0, p))
        return gx, None, None


def circular_pad(x: Tensor, pad: int, dim: int = -1) -> Tensor:
    """Wrap one axis (default the last): (N, C, L) -> (N, C, L + 2 pad), x[..., L-pad:] ⊕ x ⊕ x[..., :pad].

    The same values as ``nn.Conv1d(padding_mode="circular")``, built by one `torch.cat`
    (torch's mode writes the wrap by in-place slice copies, ~30 % of a PPO update's time on
    the 2-core machine); when x needs a gradient, by `_CircularPad`, whose backward is one
    copy of the gradient's centre plus two pad-wide adds.
    """
    if pad == 0:
        return x
    dim = dim % x.dim()
    if x.requires_grad and torch.is_grad_enabled() and not torch.jit.is_tracing():
        return _CircularPad.apply(x, pad, dim)
    return torch.cat([x.narrow(dim, x.shape[dim] - pad, pad), x, x.narrow(dim, 0, pad)], dim=dim)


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

    def channels_last(self, x: Tensor) -> Tensor:
        """(N, L, C_in) -> (N, L_out, C_out), both contiguous: the convolution in the
        channels-last layout (module docstring). C_in = 1: y = unfold(x_pad)(N L_out, K) @ w(K, C_out) + b;
        else `conv2d` on x_pad viewed as (N, C_in, 1, L + 2p) with channels-last strides."""
        xp = circular_pad(x, self.wrap, dim=1)  # (N, L + 2p, C_in)
        n = xp.shape[0]
        k = self.kernel_size[0]
        s = self.stride[0]
        if self.in_channels == 1:
            cols = xp.squeeze(2).unfold(1, k, s)  # (N, L_out, K): cols[n, j, k] = x_pad[n, s j + k]
            y = torch.addmm(self.bias, cols.reshape(-1, k), self.weight.view(self.out_channels, k).t())
            return y.view(n, -1, self.out_channels)
        x4 = xp.permute(0, 2, 1).unsqueeze(2)  # (N, C_in, 1, L + 2p), channels-last strides (a view)
        w4 = self.weight.unsqueeze(2).contiguous(memory_format=torch.channels_last)  # (C_out, C_in, 1, K)
        y4 = F.conv2d(x4, w4, self.bias, (1, s))  # (N, C_out, 1, L_out), channels-last
        return y4.squeeze(2).permute(0, 2, 1).contiguous()  # a view when oneDNN kept the layout

    def takes_circulant(self, x: Tensor) -> bool:
        """Whether `forward` evaluates x (N, C_in, L) as one circulant GEMM: AMX, a bf16 batch
        of ≥ `MATMUL_MIN_BATCH` rows, the built length."""
        return _AMX and x.shape[0] >= MATMUL_MIN_BATCH and x.shape[-1] == self.length and _bf16(x)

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
        if self.takes_circulant(x):
            return self.circulant(x)
        return self.direct(x)
