"""DWA expert data generation: successful trajectories only, every kept candidate, resumable."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cenav.errors import ConfigError
from cenav.expert.dataset import ShardedDataset
from cenav.expert.generate import PRESETS, generate_dataset, shard_seed

TINY = PRESETS["tiny"]


def test_generated_states_carry_several_in_limit_actions(tiny_dataset: Path) -> None:
    ds = ShardedDataset(tiny_dataset)
    assert len(ds.shards) >= TINY.min_shards and ds.complete and ds.num_pairs >= TINY.num_pairs
    a = ds.shard(0)
    per_state = np.bincount(a.action_state, minlength=len(a.state))
    assert per_state.min() >= 1 and per_state.mean() > 1.5  # multi-modal labels
    assert (np.abs(a.action).max(0) <= np.array([1.5, 1.5, 1.57]) + 1e-5).all()
    assert a.scan.dtype == np.float16 and a.scan.shape[1] == 144
    # only successful episodes are kept: some stored states lie within 1 m of their goal
    assert a.state[:, 6].min() < 1.0
    assert ds.params["preset"]["name"] == "tiny" and ds.params["dwa"]["delta"] == 0.1


def test_generation_resumes_after_a_kill_with_identical_shards(tiny_dataset: Path, tmp_path: Path) -> None:
    full = ShardedDataset(tiny_dataset)
    killed = tmp_path / "killed"
    shutil.copytree(tiny_dataset, killed)
    # simulate a kill while shard 1 was being written
    shutil.rmtree(killed / "shard_00001")
    (killed / "shard_00001.tmp").mkdir()
    (killed / "shard_00001.tmp" / "scan.npy").write_bytes(b"partial")
    manifest = json.loads((killed / "manifest.json").read_text())
    manifest["shards"], manifest["complete"] = manifest["shards"][:1], False
    (killed / "manifest.json").write_text(json.dumps(manifest))

    resumed, stats = generate_dataset(TINY, killed, seed=0)
    assert stats.shards_reused == 1 and stats.shards_written == 1
    assert [s.sha256 for s in resumed.shards] == [s.sha256 for s in full.shards]
    assert resumed.shards[1].seed == shard_seed(0, 1)
    again, stats2 = generate_dataset(TINY, killed, seed=0)  # identical request: reused
    assert stats2.shards_written == 0 and again.num_pairs == full.num_pairs


def test_a_request_with_other_parameters_is_refused(tiny_dataset: Path) -> None:
    with pytest.raises(ConfigError, match=r"other parameters.*seed"):
        generate_dataset(TINY, tiny_dataset, seed=1)


def test_the_target_size_alone_may_change_a_dataset_is_reused_or_grown(tiny_dataset: Path, tmp_path: Path) -> None:
    folder = tmp_path / "ds"
    shutil.copytree(tiny_dataset, folder)
    before = ShardedDataset(folder)
    smaller, stats = generate_dataset(replace(TINY, num_pairs=1), folder, seed=0)
    assert stats.shards_written == 0 and smaller.num_pairs == before.num_pairs  # used whole
    bigger, stats = generate_dataset(replace(TINY, num_pairs=before.num_pairs + 1), folder, seed=0)
    assert stats.shards_written >= 1 and bigger.num_pairs > before.num_pairs
    assert [s.sha256 for s in bigger.shards[: len(before.shards)]] == [s.sha256 for s in before.shards]
    with pytest.raises(ConfigError, match="other parameters"):  # any other field still refuses
        generate_dataset(replace(TINY, num_envs=TINY.num_envs + 1), folder, seed=0)


def test_a_robot_given_as_a_profile_file_is_named_by_its_profile_in_messages(tmp_path: Path) -> None:
    from cenav.embodiments.profiles import robot_label as _robot_label

    profile = tmp_path / "robot_crate-bot.yaml"  # as the service hands a user robot to its worker
    profile.write_text("name: crate-bot\nradius: 0.25\nlimits: {vx: 1.0, vy: 0.5, vyaw: 1.0}\n")
    assert _robot_label(str(profile)) == "crate-bot"
    assert _robot_label("go2") == "go2"
    assert _robot_label(str(tmp_path / "gone.yaml")) == str(tmp_path / "gone.yaml")  # unreadable: as given
