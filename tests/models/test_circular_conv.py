"""CircularConv1d: every evaluation equals torch's padding_mode="circular" (values, gradients)."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from cenav.models.circular_conv import CircularConv1d, circular_pad, silu_circular_pad
from cenav.models.encoder import StateEncoder, normalise_state
from cenav.sim.observation import SCAN_RANGE


def test_circular_pad_wraps_the_last_axis() -> None:
    x = torch.arange(6.0).view(1, 1, 6)
    assert circular_pad(x, 2).flatten().tolist() == [4, 5, 0, 1, 2, 3, 4, 5, 0, 1]
    assert circular_pad(x, 0) is x


@pytest.mark.parametrize("dim", [1, 2])
def test_circular_pad_backward_folds_the_wrap_back(dim: int) -> None:
    """The one-copy backward of `circular_pad` is the adjoint of the wrap (gradcheck, fp64)."""
    torch.manual_seed(0)
    x = torch.randn(2, 7, 5, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda t: circular_pad(t, 2, dim=dim), (x,))
    g = torch.randn_like(circular_pad(x, 2, dim=dim))
    ours = torch.autograd.grad(circular_pad(x, 2, dim=dim), x, g)[0]
    wrap = torch.cat([x.narrow(dim, x.shape[dim] - 2, 2), x, x.narrow(dim, 0, 2)], dim=dim)
    torch.testing.assert_close(ours, torch.autograd.grad(wrap, x, g)[0])


def test_silu_circular_pad_equals_silu_then_circular_pad() -> None:
    """The fused activation-and-wrap is the composite (gradcheck, fp64), with and without
    autograd."""
    torch.manual_seed(3)
    y = torch.randn(3, 9, 4, dtype=torch.float64, requires_grad=True)
    ref = circular_pad(nn.functional.silu(y), 2, dim=1)
    torch.testing.assert_close(silu_circular_pad(y, 2), ref, rtol=1e-15, atol=1e-15)
    with torch.no_grad():
        torch.testing.assert_close(silu_circular_pad(y, 2), ref, rtol=1e-15, atol=1e-15)
    assert torch.autograd.gradcheck(lambda t: silu_circular_pad(t, 2), (y,))


@pytest.mark.parametrize("shape", [(64, 72, 16), (64, 36, 32)])
def test_silu_circular_pad_is_bit_for_bit_at_the_encoders_bf16_shapes(shape: tuple[int, int, int]) -> None:
    """At the encoder's layer shapes in bf16 (training under autocast) values and gradients
    equal the composite's exactly. (The vectorised silu may differ in the last bit where the
    padded buffer's alignment changes which elements take its scalar tail: 1.5e-8 once in
    an fp32 (3, 9, 4) case; one thread here, so that no thread's share of the work starts
    mid-row and the 1,152-element rows fill whole vectors on AVX2 and AVX-512 alike: a
    failure means such a last-bit difference, not a wrong activation.)"""
    torch.manual_seed(4)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        y = torch.randn(*shape).bfloat16().requires_grad_()
        ours, ref = silu_circular_pad(y, 2), circular_pad(nn.functional.silu(y), 2, dim=1)
        assert torch.equal(ours, ref)
        g = torch.randn_like(ref)
        assert torch.equal(torch.autograd.grad(ours, y, g)[0], torch.autograd.grad(ref, y, g)[0])
    finally:
        torch.set_num_threads(threads)


def _pair(c_in: int, c_out: int, length: int) -> tuple[CircularConv1d, nn.Conv1d]:
    torch.manual_seed(c_in + c_out)
    ours = CircularConv1d(c_in, c_out, 5, 2, length)
    ref = nn.Conv1d(c_in, c_out, 5, stride=2, padding=2, padding_mode="circular")
    ours.load_state_dict(ref.state_dict())  # a checkpoint of torch's circular conv loads as is
    return ours, ref


@pytest.mark.parametrize(("c_in", "c_out", "length"), [(1, 16, 144), (16, 32, 72), (32, 32, 36), (3, 4, 11)])
@pytest.mark.parametrize("path", ["direct", "channels_last", "unfolded"])
def test_every_path_equals_torch_circular_conv(c_in: int, c_out: int, length: int, path: str) -> None:
    ours, ref = _pair(c_in, c_out, length)
    x = torch.randn(8, c_in, length, requires_grad=True)
    if path in ("channels_last", "unfolded"):  # (N, L, C) in and out
        y = getattr(ours, path)(x.transpose(1, 2).contiguous()).transpose(1, 2)
    else:
        y = getattr(ours, path)(x)
    y_ref = ref(x)
    assert y.shape == y_ref.shape == (8, c_out, ours.out_length)
    torch.testing.assert_close(y, y_ref, atol=1e-5, rtol=1e-5)
    g = torch.randn_like(y)
    grads = torch.autograd.grad(y, (x, ours.weight, ours.bias), g)
    grads_ref = torch.autograd.grad(y_ref, (x, ref.weight, ref.bias), g)
    for a, b in zip(grads, grads_ref, strict=True):
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)


def test_forward_under_bf16_autocast_at_training_batch_size() -> None:
    """The training minibatch's size and dtype (bf16 autocast on a CPU that has it)."""
    ours, ref = _pair(16, 32, 72)
    x = torch.randn(512, 16, 72)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = ours(x)
    torch.testing.assert_close(y.float(), ref(x), atol=0.1, rtol=0.05)


def test_encoder_cnn_is_equivariant_to_a_rotation_by_its_total_stride() -> None:
    """Wrap-around padding: rotating the scan by 8 rays (strides 2·2·2) rotates the features."""
    torch.manual_seed(1)
    enc = StateEncoder()
    x = torch.rand(4, 1, 144)
    torch.testing.assert_close(enc.cnn(torch.roll(x, 8, dims=-1)), torch.roll(enc.cnn(x), 1, dims=-1))


@pytest.mark.parametrize("batch", [1, 300])
def test_encoder_equals_the_channels_first_cnn_and_mlp(batch: int) -> None:
    """The encoder's channels-last path (features in (L, C) order, read by the MLP's
    reordered scan columns) gives the embedding of `cnn`'s channels-first features
    concatenated with the state, so checkpoints trained through `cnn` keep their meaning
    (values and gradients)."""
    torch.manual_seed(2)
    enc = StateEncoder()
    scan, state = 4.0 * torch.rand(batch, 144), torch.randn(batch, 7)

    def channels_first() -> torch.Tensor:
        feat = enc.cnn((scan / SCAN_RANGE).unsqueeze(1)).flatten(1)
        return enc.mlp(torch.cat([feat, normalise_state(state)], dim=1))

    ours, ref = enc(scan, state), channels_first()
    torch.testing.assert_close(ours, ref, atol=1e-5, rtol=1e-5)
    params = list(enc.parameters())
    g = torch.randn_like(ref)
    for a, b in zip(torch.autograd.grad(ours, params, g), torch.autograd.grad(ref, params, g), strict=True):
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)
