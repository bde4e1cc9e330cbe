"""Shipped General Experts: fp16 files with a manifest, loaded by name and checksum-verified."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.shipped import (
    find_shipped,
    load_shipped,
    probe_batch,
    probe_value,
    ship_expert,
    shipped_experts,
)
from cenav.models.velflow import VelFlowParams

SMALL = VelFlowParams(num_layers=2, hidden=16, encoder=EncoderParams(channels=(4, 4, 4), hidden=16, embed_dim=16))


def _tiny_checkpoint(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    return save_expert(tmp_path / "expert.pt", build_expert("velflow", SMALL), extra={"metrics": {}})


def test_ship_round_trip_keeps_the_density_to_fp16_precision_and_records_the_probe(tmp_path: Path) -> None:
    src = _tiny_checkpoint(tmp_path)
    shipped = ship_expert(src, "ge-test", {"heldout_loss": -1.0, "loss_name": "nll"}, directory=tmp_path / "ship")
    assert shipped.path.stat().st_size < src.stat().st_size  # half-precision weights
    model = load_shipped("ge-test", directory=tmp_path / "ship")
    assert next(model.parameters()).dtype == torch.float32
    original = build_expert("velflow", SMALL)
    original.load_state_dict(torch.load(src, weights_only=True)["state_dict"])
    assert probe_value(model) == pytest.approx(probe_value(original.eval()), abs=0.05)
    manifest = json.loads((tmp_path / "ship" / "manifest.json").read_text())["experts"]["ge-test"]
    assert manifest["probe_log_density"] == pytest.approx(probe_value(model), abs=1e-5)


def test_a_modified_shipped_file_is_refused_by_its_checksum(tmp_path: Path) -> None:
    ship_expert(_tiny_checkpoint(tmp_path), "ge-test", {}, directory=tmp_path / "ship")
    with open(tmp_path / "ship" / "ge-test.pt", "ab") as f:
        f.write(b"x")
    with pytest.raises(ConfigError, match="checksum"):
        load_shipped("ge-test", directory=tmp_path / "ship")
    with pytest.raises(ConfigError, match="no shipped expert"):
        load_shipped("ge-nope", directory=tmp_path / "ship")


def test_the_shipped_velflow_loads_and_matches_its_manifest() -> None:
    entry = find_shipped("ge-velflow")
    assert entry is not None, "a clone must ship the General Expert (cenav/models/shipped/manifest.json)"
    model = load_shipped("ge-velflow")  # verifies the sha256
    scan, state, _ = probe_batch()
    sample = model.sample(scan, state, n=4)
    assert sample.shape == (1, 4, 3)
    assert probe_value(model) == pytest.approx(entry.info["probe_log_density"], abs=1e-4)
    assert entry.info["heldout_loss"] < -1.725  # better than the quick expert (issue 10)
    assert entry.info["dataset"]["pairs"] >= 10_000_000 and entry.info["suite"]["version"] == 2


def test_the_three_experts_are_shipped_from_one_dataset() -> None:
    entries = {e.name: e for e in shipped_experts() if e.name in ("ge-velflow", "ge-regression", "ge-diffusion")}
    assert len(entries) == 3
    assert len({e.info["dataset"]["checksum"] for e in entries.values()}) == 1
    # trained as the project trains a General Expert (docs/DESIGN.md §3): data that executes a
    # kept candidate, velocity dropout GE_VELOCITY_DROPOUT
    from cenav.expert.pretrain import GE_VELOCITY_DROPOUT

    for e in entries.values():
        assert e.info["dataset"]["execute"] == "kept" and e.info["velocity_dropout"] == GE_VELOCITY_DROPOUT, e.name
    sizes = [e.info["parameters"] for e in entries.values()]
    assert max(sizes) < 1.01 * min(sizes)  # the same size (paper §4.3: the ablation experts match VelFlow)


def test_every_manifest_entry_names_a_file_of_the_package() -> None:
    for e in shipped_experts():
        assert e.path.is_file(), e.path
        for key in ("dataset", "suite", "heldout_loss", "train_steps", "train_seconds", "git_commit"):
            assert key in e.info, (e.name, key)


def test_the_vocabulary_names_exactly_the_shipped_experts() -> None:
    from cenav import vocabulary

    assert set(vocabulary.SHIPPED_EXPERTS) == {e.name for e in shipped_experts()}
