"""Expert checkpoints round-trip and refuse the wrong kind or a corrupt file."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.models.checkpoint import build_expert, load_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.expert import EXPERT_KINDS, Expert, ExpertBatch
from cenav.models.velflow import VelFlow, VelFlowParams


def _count(m: torch.nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def test_ablation_experts_have_velflows_parameter_count_within_ten_percent() -> None:
    flow = _count(build_expert("velflow"))
    for kind in ("regression", "diffusion"):
        assert abs(_count(build_expert(kind)) / flow - 1.0) < 0.10, kind


def test_save_load_round_trip_keeps_log_prob(tmp_path: Path) -> None:
    torch.manual_seed(0)
    flow = VelFlow(VelFlowParams(num_layers=4, hidden=32, encoder=EncoderParams(hidden=32, embed_dim=32)))
    for layer in flow.layers:
        torch.nn.init.normal_(layer.out.weight, std=0.2)
    path = save_expert(tmp_path / "e.pt", flow, {"note": "x"})
    loaded = load_expert(path, expect_kind="velflow")
    scan, state, x = torch.rand(8, 144) * 4, torch.randn(8, 7), torch.rand(8, 3) - 0.5
    torch.testing.assert_close(loaded.log_prob(x, scan, state), flow.log_prob(x, scan, state))
    assert loaded.params == flow.params


@pytest.mark.parametrize("kind", EXPERT_KINDS)
def test_every_kind_round_trips_and_samples_e_n_3(tmp_path: Path, kind: str) -> None:
    model = build_expert(kind)
    loaded = load_expert(save_expert(tmp_path / f"{kind}.pt", model), expect_kind=kind)
    assert isinstance(loaded, Expert) and loaded.kind == kind
    scan, state = torch.rand(3, 144) * 4, torch.randn(3, 7)
    with torch.no_grad():
        out = loaded.sample(scan, state, n=2)
        loss = loaded.loss(ExpertBatch(scan, state, torch.rand(3, 3)))
    assert out.shape == (3, 2, 3) and torch.isfinite(loss)


def test_loading_another_kind_is_a_config_error(tmp_path: Path) -> None:
    path = save_expert(tmp_path / "r.pt", build_expert("regression"))
    with pytest.raises(ConfigError, match=r"'regression' expert.*'velflow' expert is required"):
        load_expert(path, expect_kind="velflow")


def test_corrupt_or_missing_checkpoint_is_a_config_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="corrupt"):
        load_expert(bad)
    with pytest.raises(ConfigError, match="does not exist"):
        load_expert(tmp_path / "none.pt")
    with pytest.raises(ConfigError, match="unknown expert kind"):
        build_expert("gan")
