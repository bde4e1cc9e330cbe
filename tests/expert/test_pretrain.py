"""Stage-1 training end to end on the tiny preset: checkpoints, resume, cancel, metrics."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.expert.pretrain import PretrainConfig, pretrain
from cenav.models.checkpoint import load_expert
from cenav.reporting import Cancelled, NullReporter


class RecordingReporter(NullReporter):
    """Keeps metrics; asks to stop after `stop_after` metric calls (None: never)."""

    def __init__(self, stop_after: int | None = None) -> None:
        self.metrics: list[tuple[str, float, int | None]] = []
        self.stop_after = stop_after

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        self.metrics.append((name, value, step))

    def should_stop(self) -> bool:
        return self.stop_after is not None and len(self.metrics) >= self.stop_after


def _out(tiny_dataset: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(tiny_dataset, out / "dataset")  # same params: reused, not regenerated
    return out


CFG = PretrainConfig(preset="tiny", steps=12, batch_size=64, checkpoint_every=6, log_every=3, val_batches=2, num_threads=1)


def test_tiny_pretrain_writes_expert_metrics_and_resumes(tiny_dataset: Path, tmp_path: Path) -> None:
    out = _out(tiny_dataset, tmp_path)
    rep = RecordingReporter()
    result = pretrain(CFG, out, rep)
    names = {n for n, _, _ in rep.metrics}
    assert {"train/nll", "val/nll"} <= names
    assert result.steps == 12 and (out / "checkpoints" / "last.pt").exists()
    metrics = json.loads((out / "metrics.json").read_text())
    assert torch.isfinite(torch.tensor(metrics["val/nll"])) and metrics["dataset/pairs"] > 0
    expert = load_expert(result.checkpoint, expect_kind="velflow")
    assert expert.sample(torch.rand(2, 144) * 4, torch.randn(2, 7), n=3).shape == (2, 3, 3)
    again = pretrain(CFG, out, RecordingReporter())  # resumes at step 12: nothing to do
    assert again.steps == 12


def test_cancel_saves_a_checkpoint_then_raises(tiny_dataset: Path, tmp_path: Path) -> None:
    out = _out(tiny_dataset, tmp_path)
    with pytest.raises(Cancelled):
        pretrain(CFG, out, RecordingReporter(stop_after=3))
    step = torch.load(out / "checkpoints" / "last.pt", weights_only=False)["step"]
    assert 0 < step < 12
    result = pretrain(CFG, out, RecordingReporter())
    assert result.steps == 12


def test_regression_cannot_resume_a_velflow_run(tiny_dataset: Path, tmp_path: Path) -> None:
    out = _out(tiny_dataset, tmp_path)
    reg = PretrainConfig(preset="tiny", expert="regression", steps=3, batch_size=32, num_threads=1, val_batches=1)
    assert "val/mse" in pretrain(reg, out, RecordingReporter()).metrics
    with pytest.raises(ConfigError, match="'regression' training checkpoint"):
        pretrain(CFG, out, RecordingReporter())
    with pytest.raises(ConfigError, match="expert must be one of"):
        pretrain(PretrainConfig(preset="tiny", expert="gan"), out)
