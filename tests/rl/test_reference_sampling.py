"""v_ref sampling during training: the bf16 copy of the frozen expert gives the samples
of bf16 autocast on the fp32 expert, bit for bit (cenav.rl.policy.bf16_linear_copy)."""

from __future__ import annotations

import pytest
import torch

from cenav.models.checkpoint import build_expert
from cenav.models.encoder import EncoderParams
from cenav.models.velflow import VelFlowParams
from cenav.rl.policy import bf16_linear_copy, sample_reference


@pytest.mark.parametrize("kind", ["velflow", "regression"])
def test_the_bf16_copy_samples_what_autocast_samples(kind: str) -> None:
    enc = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)
    params = VelFlowParams(num_layers=3, hidden=32, encoder=enc) if kind == "velflow" else None
    expert = (build_expert(kind, params) if params else build_expert(kind)).eval()
    copy = bf16_linear_copy(expert)
    assert all(p.dtype == torch.float32 for p in expert.parameters())  # the original is untouched
    assert any(p.dtype == torch.bfloat16 for p in copy.parameters())
    g = torch.Generator().manual_seed(0)
    scan, state = torch.rand(300, 144, generator=g) * 10.0, torch.randn(300, 7, generator=g)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        a = sample_reference(expert, scan, state, torch.Generator().manual_seed(1))
        b = sample_reference(copy, scan, state, torch.Generator().manual_seed(1))
    assert a.dtype == b.dtype == torch.float32 and torch.equal(a, b)
