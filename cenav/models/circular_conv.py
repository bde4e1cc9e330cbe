"""CircularConv1d: a strided 1-D convolution over a 360° scan, with wrap-around padding.

Two exact evaluations of the same map (docs/DESIGN.md §5, "Training throughput"):

- direct: `circular_pad` then `torch.nn.functional.conv1d`, channels first (N, C, L);
- channels-last: the same convolution on (N, L, C), the layout in which oneDNN's
  small-channel kernels run faster forward + backward (~2× on an AVX2 CPU; on an AMX CPU
  in bf16 also faster than the banded circulant GEMM this module used there until
  700c635): `conv2d` on the (N, C, 1, L) channels-last view, for every layer (the
  one-input-channel layer took one GEMM of the unfolded windows until 08810cc,
  `unfolded`, kept for `benchmarks/encoder_layout.py`).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

__all__ = ["CircularConv1d", "circular_pad", "silu_circular_pad"]


def _fold_wrap(g: Tensor, pad: int, dim: int) -> Tensor:
    """Adjoint of the circular wrap along `dim`: (…, L + 2 pad, …) -> (…, L, …),
    g_x = g[p : p + L], g_x[:p] += g[L + p:], g_x[L − p:] += g[:p]."""
    length = g.shape[dim] - 2 * pad
    gx = g.narrow(dim, pad, length).clone()
    gx.narrow(dim, 0, pad).add_(g.narrow(dim, length + pad, pad))
    gx.narrow(dim, length - pad, pad).add_(g.narrow(dim, 0, pad))
    return gx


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
        return _fold_wrap(g, ctx.pad, ctx.dim), None, None


def _silu_into_padded(y: Tensor, pad: int) -> Tensor:
    """out (N, L + 2 pad, C): out[:, pad : pad + L] = silu(y), then the wrap copied from it."""
    n, length, c = y.shape
    out = y.new_empty(n, length + 2 * pad, c)
    torch.ops.aten.silu.out(y, out=out.narrow(1, pad, length))
    out.narrow(1, 0, pad).copy_(out.narrow(1, length, pad))
    out.narrow(1, length + pad, pad).copy_(out.narrow(1, pad, pad))
    return out


class _SiluCircularPad(torch.autograd.Function):
    """silu then circular_pad along axis 1 of (N, L, C), written once: silu's output goes
    straight into the padded buffer's centre and the wrap is copied from it (the separate
    ops write silu's output, then copy all of it into the `cat`). Backward: the gradient's
    wrap is folded back (`_fold_wrap`, as in `_CircularPad`), then silu's backward. Values and gradients
    are ``circular_pad(F.silu(y), pad, 1)``'s: bit for bit at the encoder's bf16 shapes,
    else up to the last bit of the vectorised silu (its scalar tail depends on alignment)."""

    @staticmethod
    def forward(ctx, y: Tensor, pad: int) -> Tensor:  # type: ignore[override]
        ctx.save_for_backward(y)
        ctx.pad = pad
        return _silu_into_padded(y, pad)

    @staticmethod
    def backward(ctx, g: Tensor) -> tuple[Tensor, None]:  # type: ignore[override]
        (y,) = ctx.saved_tensors
        return torch.ops.aten.silu_backward(_fold_wrap(g, ctx.pad, 1), y), None


def silu_circular_pad(y: Tensor, pad: int) -> Tensor:
    """(N, L, C) -> (N, L + 2 pad, C): ``circular_pad(F.silu(y), pad, dim=1)`` in one write
    of the padded activation (`_SiluCircularPad`; ~1.5 ms of ~11 ms saved per layer of a
    6,144-sample bf16 minibatch's forward + backward, 2 threads)."""
    if pad == 0:
        return F.silu(y)
    if torch.jit.is_tracing():  # a traced graph records the composite ops
        return circular_pad(F.silu(y), pad, 1)
    if y.requires_grad and torch.is_grad_enabled():
        return _SiluCircularPad.apply(y, pad)
    return _silu_into_padded(y, pad)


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
        multiply-adds in one matrix product. Slower than `channels_last` on the AMX CPU in
        bf16: 2.2–2.3× for the whole encoder's forward + backward (1 thread), and 15.8
        against 7.8 ms for the one-channel first layer on a 6,144-sample minibatch
        (2 threads; docs/DESIGN.md §5)."""
        xp = circular_pad(x, self.wrap, dim=1)  # (N, L + 2p, C_in)
        n, k = xp.shape[0], self.kernel_size[0]
        cols = xp.unfold(1, k, self.stride[0])  # (N, L_out, C_in, K): cols[n, j, c, k] = x_pad[n, s j + k, c]
        w = self.weight.view(self.out_channels, self.in_channels * k)  # (C_out, C_in K), c-major like cols
        y = torch.addmm(self.bias, cols.reshape(-1, self.in_channels * k), w.t())
        return y.view(n, -1, self.out_channels)

    def channels_last(self, x: Tensor) -> Tensor:
        """(N, L, C_in) -> (N, L_out, C_out), both contiguous: the convolution in the
        channels-last layout (module docstring): `conv2d` on x_pad viewed as
        (N, C_in, 1, L + 2p) with channels-last strides."""
        return self.channels_last_padded(circular_pad(x, self.wrap, dim=1))

    def channels_last_padded(self, xp: Tensor) -> Tensor:
        """`channels_last` of an input already padded by the wrap: xp (N, L + 2p, C_in) ->
        (N, L_out, C_out) (the encoder pads each layer's input as it writes it,
        `silu_circular_pad`)."""
        s = self.stride[0]
        x4 = xp.permute(0, 2, 1).unsqueeze(2)  # (N, C_in, 1, L + 2p), channels-last strides (a view)
        w4 = self.weight.unsqueeze(2).contiguous(memory_format=torch.channels_last)  # (C_out, C_in, 1, K)
        y4 = F.conv2d(x4, w4, self.bias, (1, s))  # (N, C_out, 1, L_out), channels-last
        # a view when oneDNN kept the layout; for C_in = 1 it gives (N, C_out, 1, L_out)
        # contiguous and this is a copy, still faster than the unfolded GEMM
        return y4.squeeze(2).permute(0, 2, 1).contiguous()

    def forward(self, x: Tensor) -> Tensor:
        """Convolve x (N, C_in, L) -> (N, C_out, L_out) (`direct`)."""
        return self.direct(x)
