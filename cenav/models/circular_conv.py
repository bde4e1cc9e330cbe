"""CircularConv1d: a strided 1-D convolution over a 360° scan, with wrap-around padding.

Two exact evaluations of the same map (docs/DESIGN.md §5, "Training throughput"):

- direct: `circular_pad` then `torch.nn.functional.conv1d`, channels first (N, C, L);
- channels-last: the same convolution on (N, L, C), the layout in which oneDNN's
  small-channel kernels run faster forward + backward (~2× on an AVX2 CPU; on an AMX CPU
  in bf16 also faster than the banded circulant GEMM this module used there until
  2026-12-21): a single input channel as one GEMM of the unfolded windows (`unfolded`),
  y[n, j] = Σ_k x[n, s j + k] w[:, 0, k] + b, more channels as `conv2d` on the
  (N, C, 1, L) channels-last view.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

__all__ = ["CircularConv1d", "circular_pad"]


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


class CircularConv1d(nn.Conv1d):
    """(N, C_in, L) -> (N, C_out, L_out): conv with kernel K, stride s, circular padding K // 2.

    Its parameters are an `nn.Conv1d`'s (weight (C_out, C_in, K), bias (C_out,)), so
    checkpoints of ``nn.Conv1d(..., padding=K // 2, padding_mode="circular")`` load
    unchanged; L_out = (L + 2 (K // 2) − K) // s + 1.

    Args:
        in_channels, out_channels, kernel_size, stride: as `nn.Conv1d`.
        length: L, the input length [samples] (it fixes L_out).
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int, length: int) -> None:
        super().__init__(in_channels, out_channels, kernel_size, stride=stride)
        self.wrap = kernel_size // 2
        self.length = length
        self.out_length = (length + 2 * self.wrap - kernel_size) // stride + 1

    def direct(self, x: Tensor) -> Tensor:
        """(N, C_in, L) -> (N, C_out, L_out) by `circular_pad` and `F.conv1d`."""
        return F.conv1d(circular_pad(x, self.wrap), self.weight, self.bias, self.stride)

    def unfolded(self, x: Tensor) -> Tensor:
        """(N, L, C_in) -> (N, L_out, C_out), both contiguous: the convolution as one GEMM of
        the unfolded windows (im2col), y[n, j, o] = Σ_{c,k} x_pad[n, s j + k, c] w[o, c, k] + b[o],
        i.e. cols (N L_out, C_in K) @ w.view(C_out, C_in K)ᵀ: a direct convolution's
        multiply-adds in one matrix product. `channels_last` takes it for C_in = 1 only: for
        the encoder's 16- and 32-channel layers, forward + backward of the whole encoder ran
        2.2–2.3× slower this way than with `conv2d` (AMX, bf16, 1 thread; docs/DESIGN.md §5)."""
        xp = circular_pad(x, self.wrap, dim=1)  # (N, L + 2p, C_in)
        n, k = xp.shape[0], self.kernel_size[0]
        cols = xp.unfold(1, k, self.stride[0])  # (N, L_out, C_in, K): cols[n, j, c, k] = x_pad[n, s j + k, c]
        w = self.weight.view(self.out_channels, self.in_channels * k)  # (C_out, C_in K), c-major like cols
        y = torch.addmm(self.bias, cols.reshape(-1, self.in_channels * k), w.t())
        return y.view(n, -1, self.out_channels)

    def channels_last(self, x: Tensor) -> Tensor:
        """(N, L, C_in) -> (N, L_out, C_out), both contiguous: the convolution in the
        channels-last layout (module docstring). C_in = 1: `unfolded`; else `conv2d` on
        x_pad viewed as (N, C_in, 1, L + 2p) with channels-last strides."""
        if self.in_channels == 1:
            return self.unfolded(x)
        xp = circular_pad(x, self.wrap, dim=1)  # (N, L + 2p, C_in)
        s = self.stride[0]
        x4 = xp.permute(0, 2, 1).unsqueeze(2)  # (N, C_in, 1, L + 2p), channels-last strides (a view)
        w4 = self.weight.unsqueeze(2).contiguous(memory_format=torch.channels_last)  # (C_out, C_in, 1, K)
        y4 = F.conv2d(x4, w4, self.bias, (1, s))  # (N, C_out, 1, L_out), channels-last
        return y4.squeeze(2).permute(0, 2, 1).contiguous()  # a view when oneDNN kept the layout

    def forward(self, x: Tensor) -> Tensor:
        """Convolve x (N, C_in, L) -> (N, C_out, L_out) (`direct`)."""
        return self.direct(x)
