"""Past-motion dropout of the expert's velocity input (PretrainConfig.velocity_dropout)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.expert.pretrain import PretrainConfig, drop_velocity, pretrain
from cenav.models.checkpoint import load_expert_file
from cenav.models.expert import ExpertBatch


def _batch(n: int = 4000) -> ExpertBatch:
    g = torch.Generator().manual_seed(0)
    return ExpertBatch(torch.rand(n, 144, generator=g) * 4, torch.rand(n, 7, generator=g) + 0.1,
                       torch.rand(n, 3, generator=g))


def test_dropout_zeroes_only_the_velocity_of_a_share_p_of_the_pairs_reproducibly() -> None:
    b = _batch()
    out = drop_velocity(b, 0.5, seed=0, step=7)
    dropped = (out.state[:, 3:6] == 0).all(1)
    assert abs(float(dropped.float().mean()) - 0.5) < 0.03
    assert torch.equal(out.state[:, [0, 1, 2, 6]], b.state[:, [0, 1, 2, 6]])  # goal direction, distance kept
    assert torch.equal(out.state[~dropped], b.state[~dropped])
    assert torch.equal(out.scan, b.scan) and torch.equal(out.action, b.action)
    assert torch.equal(drop_velocity(b, 0.5, seed=0, step=7).state, out.state)  # (seed, step) -> same draw
    assert not torch.equal(drop_velocity(b, 0.5, seed=0, step=8).state, out.state)
    assert drop_velocity(b, 0.0, seed=0, step=7) is b


def test_pretrain_records_the_dropout_and_refuses_a_bad_share(tmp_path: Path, tiny_dataset: Path) -> None:
    with pytest.raises(ConfigError, match="velocity_dropout"):
        PretrainConfig(preset="tiny", velocity_dropout=1.0).validate()
    config = PretrainConfig(preset="tiny", expert="regression", steps=3, velocity_dropout=0.5,
                            dataset_dir=str(tiny_dataset), num_threads=1)
    result = pretrain(config, tmp_path / "run")
    extra = load_expert_file(result.checkpoint)["extra"]
    assert extra["config"]["velocity_dropout"] == 0.5 and extra["velocity_dropout"] == 0.5
    assert PretrainConfig().dropout == 0.5 and PretrainConfig.for_baseline("dp", "go2").dropout == 0.0
