"""Robot datasets for the Table 2 imitation baselines: DWA through the robot's own plant."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.embodiments import get_profile
from cenav.errors import ConfigError
from cenav.expert.dataset import ShardedDataset
from cenav.expert.generate import PRESETS, generate_dataset, robot_dwa_params, rollout_shard
from cenav.expert.pretrain import PretrainConfig, pretrain
from cenav.models.checkpoint import load_expert_file

TINY = PRESETS["tiny"]
# one env: consecutive stored states of an episode are consecutive time steps
ONE_ENV = dataclasses.replace(TINY, num_envs=1, pairs_per_shard=150)


def _velocity_follows_command(robot: str) -> float:
    """Fraction of steps whose next stored velocity (state[3:6]) equals the stored command."""
    torch.set_num_threads(1)
    roll = rollout_shard(ONE_ENV, robot_dwa_params(robot), seed=0, robot=robot, labels="best")
    assert len(roll.state) > 20 and len(roll.action) == len(roll.state)  # one label per state
    assert (roll.action_state == np.arange(len(roll.state))).all()
    gap = np.abs(roll.state[1:, 3:6] - roll.action[:-1]).max(1)
    return float((gap < 1e-4).mean())


def test_go2_states_carry_its_tracking_error_while_the_ideal_plant_tracks_exactly() -> None:
    assert _velocity_follows_command("ideal") > 0.9  # only episode starts differ
    assert _velocity_follows_command("go2") < 0.1


@pytest.fixture(scope="module")
def bc_go2(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny bc baseline trained for go2 (its folder: dataset/, expert.pt)."""
    out = tmp_path_factory.mktemp("bc") / "bc-go2"
    cfg = PretrainConfig.for_baseline(
        "bc", "go2", preset="tiny", steps=4, batch_size=64, checkpoint_every=4, log_every=2,
        val_batches=1, num_threads=1,
    )
    pretrain(cfg, out)
    return out


def test_bc_dataset_records_go2_and_labels_each_state_with_one_go2_command(bc_go2: Path) -> None:
    ds = ShardedDataset(bc_go2 / "dataset")
    assert ds.params["robot"] == "go2" and ds.params["labels"] == "best"
    go2 = get_profile("go2")
    assert ds.params["dwa"]["robot_radius"] == pytest.approx(robot_dwa_params("go2").robot_radius)
    assert ds.params["dwa"]["robot_radius"] > go2.radius  # DWA tuned to Go2's footprint
    a = ds.shard(0)
    assert len(a.action) == len(a.state)
    assert go2.limits.vy < 1.5  # so the next line tests Go2's lateral limit, not DWA's
    assert np.abs(a.action[:, 1]).max() <= go2.limits.vy + 1e-5
    extra = load_expert_file(bc_go2 / "expert.pt")["extra"]
    assert extra["baseline"] == "bc" and extra["robot"] == "go2"
    assert load_expert_file(bc_go2 / "expert.pt")["kind"] == "regression"


def test_a_dataset_of_another_robot_is_refused(bc_go2: Path) -> None:
    with pytest.raises(ConfigError, match="robot"):
        generate_dataset(TINY, bc_go2 / "dataset", robot="spot", labels="best")
    with pytest.raises(ConfigError, match="other parameters"):
        generate_dataset(TINY, bc_go2 / "dataset", robot="ideal", labels="best")
    manifest = json.loads((bc_go2 / "dataset" / "manifest.json").read_text())
    assert manifest["params"]["robot"] == "go2"  # untouched


def test_dp_reuses_the_bc_dataset_of_the_same_robot(bc_go2: Path, tmp_path: Path) -> None:
    cfg = PretrainConfig.for_baseline(
        "dp", "go2", preset="tiny", steps=2, batch_size=32, checkpoint_every=2, log_every=1,
        val_batches=1, num_threads=1, dataset_dir=str(bc_go2 / "dataset"),
    )
    result = pretrain(cfg, tmp_path / "dp-go2")
    payload = load_expert_file(result.checkpoint)
    assert payload["kind"] == "diffusion" and payload["extra"]["baseline"] == "dp"
    assert result.metrics["dataset/generation_s"] == 0.0  # nothing regenerated


def test_unknown_robot_or_baseline_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="robodog"):
        generate_dataset(TINY, tmp_path / "ds", robot="robodog")
    assert not (tmp_path / "ds").exists()  # refused before writing anything
    with pytest.raises(ConfigError, match="robodog"):
        PretrainConfig(robot="robodog").validate()
    with pytest.raises(ConfigError, match="baseline"):
        PretrainConfig.for_baseline("gail", "go2")
    with pytest.raises(ConfigError, match="regression"):
        PretrainConfig(baseline="bc", expert="velflow").validate()
    result = CliRunner().invoke(
        _app, ["pretrain", "--baseline", "bc", "--robot", "robodog", "--preset", "tiny", "--out", str(tmp_path / "o")]
    )
    assert isinstance(result.exception, ConfigError) and "robodog" in str(result.exception)
    assert not (tmp_path / "o").exists()
