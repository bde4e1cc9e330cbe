"""Stage-1 training end to end on the tiny preset: checkpoints, resume, cancel, metrics."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.expert.dataset import ShardedDataset
from cenav.expert.pretrain import BestValidation, PretrainConfig, pretrain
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


def test_best_validation_counts_validations_without_improvement() -> None:
    model = torch.nn.Linear(2, 1)
    best = BestValidation().update(1.0, 10, model, 0.1)
    assert (best.loss, best.step, best.stale) == (1.0, 10, 0) and best.state is not None
    best = best.update(0.95, 20, model, 0.1)  # lower, but by less than min_improvement
    assert (best.loss, best.step, best.stale) == (1.0, 10, 1)
    assert best.update(0.5, 30, model, 0.1).stale == 0


def test_patience_stops_on_a_plateau_and_keeps_the_best_weights(tiny_dataset: Path, tmp_path: Path) -> None:
    out = _out(tiny_dataset, tmp_path)
    # min_improvement so large that only the first validation (from +inf) improves
    cfg = replace(CFG, steps=100, patience=2, min_improvement=1e9)
    result = pretrain(cfg, out, RecordingReporter())
    assert result.steps == 18  # validations at 6 (best), 12, 18 (2 without improvement)
    assert result.metrics["train/best_step"] == 6.0
    history = json.loads((out / "val_history.json").read_text())["rows"]
    assert [h[0] for h in history] == [6, 12, 18] and history[0][1] <= history[-1][1]
    ck = torch.load(out / "checkpoints" / "last.pt", weights_only=False)
    expert = load_expert(result.checkpoint, expect_kind="velflow")
    for name, tensor in expert.state_dict().items():
        assert torch.equal(tensor, ck["best"]["state"][name])
    assert not all(torch.equal(ck["model"][k], ck["best"]["state"][k]) for k in ck["model"])
    assert pretrain(cfg, out, RecordingReporter()).steps == 18  # resuming a stopped run trains no more
    with pytest.raises(ConfigError, match="patience"):
        replace(CFG, patience=0).validate()


def test_init_starts_from_an_experts_weights_and_a_driver_relabels_its_states(tiny_dataset: Path, tmp_path: Path) -> None:
    """A DAgger round: the first run's expert drives the second run's data and is its start."""
    first = pretrain(CFG, _out(tiny_dataset, tmp_path)).checkpoint
    start = load_expert(first)
    cfg = replace(CFG, steps=1, lr=1e-12, driver=str(first), init=str(first))  # lr ~ 0: weights stay
    res = pretrain(cfg, tmp_path / "round")
    after = load_expert(res.checkpoint)
    for (name, a), b in zip(start.state_dict().items(), after.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, msg=name)
    from cenav.expert.dataset import ShardedDataset
    from cenav.models.shipped import file_sha256

    sha = file_sha256(first)
    assert ShardedDataset(res.dataset).params["driver"] == f"{first}:{sha}"
    extra = torch.load(res.checkpoint, weights_only=True)["extra"]
    assert extra["driver"] == extra["init"] == f"{first}:{sha}" and extra["execute"] == "driver"
    # the same folder resumed from other weights is refused, not silently continued
    with pytest.raises(ConfigError, match="started from"):
        pretrain(replace(cfg, steps=2, init=None), tmp_path / "round")


def test_driver_and_init_are_checked_before_any_work(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"init 'nope\.pt' is neither"):
        PretrainConfig(preset="tiny", init="nope.pt").validate()
    with pytest.raises(ConfigError, match="for General Experts"):
        PretrainConfig.for_baseline("bc", "go2", preset="tiny", driver="ge-velflow").validate()
    with pytest.raises(ConfigError, match="is a regression expert, not velflow"):
        pretrain(replace(CFG, init="ge-regression"), tmp_path / "x")
    assert not (tmp_path / "x").exists()  # refused before any file is written


def test_state_weighting_trains_and_is_recorded_and_bad_weightings_are_refused(
        tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    asked: list[str] = []
    batches = ShardedDataset.batches

    def spy(self: ShardedDataset, *args: object, weighting: str = "pairs", **kw: object):  # type: ignore[no-untyped-def]
        asked.append(weighting)
        return batches(self, *args, weighting=weighting, **kw)

    monkeypatch.setattr(ShardedDataset, "batches", spy)
    out = _out(tiny_dataset, tmp_path)
    res = pretrain(replace(CFG, steps=3, weighting="states", lr_final_fraction=1.0), out)
    assert "states" in asked and "pairs" in asked  # training draws states, validation stays pair-weighted
    config = torch.load(res.checkpoint, weights_only=True)["extra"]["config"]
    assert (config["weighting"], config["lr_final_fraction"]) == ("states", 1.0)
    assert torch.isfinite(torch.tensor(res.metrics["val/nll"]))
    for other in ({"weighting": "pairs", "lr_final_fraction": 1.0}, {"weighting": "states", "lr_final_fraction": 0.5}):
        with pytest.raises(ConfigError, match="use another --out"):  # one folder, one objective and schedule
            pretrain(replace(CFG, steps=6, **other), out)
    with pytest.raises(ConfigError, match="weighting must be one of"):
        replace(CFG, weighting="actions").validate()
    with pytest.raises(ConfigError, match="lr_final_fraction"):
        replace(CFG, lr_final_fraction=0.0).validate()
