"""DWA expert data generation: successful trajectories only, every kept candidate, resumable."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cenav.errors import ConfigError
from cenav.expert.dataset import ShardedDataset
from cenav.expert.dwa import DWAParams
from cenav.expert.generate import PRESETS, generate_dataset, rollout_shard, shard_seed

TINY = replace(PRESETS["tiny"], num_pairs=2_000, pairs_per_shard=1_000)


def test_rollout_keeps_several_in_limit_actions_per_visited_state() -> None:
    roll = rollout_shard(TINY, DWAParams(), seed=3)
    assert roll.successes > 0 and len(roll.state) > 0
    per_state = np.bincount(roll.action_state, minlength=len(roll.state))
    assert per_state.min() >= 1 and per_state.mean() > 1.5  # multi-modal labels
    assert np.abs(roll.action).max(0).tolist() <= [1.5 + 1e-5, 1.5 + 1e-5, 1.57 + 1e-5]
    assert roll.scan.dtype == np.float16 and roll.scan.shape[1] == 144
    # goal distance of stored states: successful episodes end near their goal
    assert roll.state[:, 6].min() < 1.0


def test_generation_resumes_after_a_kill_with_identical_shards(tmp_path: Path) -> None:
    full, _ = generate_dataset(TINY, tmp_path / "full", seed=1)
    part = tmp_path / "part"
    one = replace(TINY, num_pairs=TINY.pairs_per_shard)  # stops after shard 0 ...
    with pytest.raises(ConfigError, match="other parameters"):
        generate_dataset(one, tmp_path / "full", seed=1)
    generate_dataset(one, part, seed=1)
    # ... then the real request on the same folder: params differ (num_pairs) -> refused,
    # so simulate the kill on a folder with the final params instead:
    ds_full = ShardedDataset(tmp_path / "full")
    killed = tmp_path / "killed"
    generate_dataset(TINY, killed, seed=1)
    import shutil

    shutil.rmtree(killed / "shard_00001")
    manifest = (killed / "manifest.json").read_text()
    import json

    m = json.loads(manifest)
    m["shards"] = m["shards"][:1]
    m["complete"] = False
    (killed / "manifest.json").write_text(json.dumps(m))
    (killed / "shard_00001.tmp").mkdir()  # partial shard left behind
    resumed, stats = generate_dataset(TINY, killed, seed=1)
    assert stats.shards_reused == 1 and stats.shards_written == 1
    assert [s.sha256 for s in resumed.shards] == [s.sha256 for s in ds_full.shards]
    assert resumed.shards[1].seed == shard_seed(1, 1)
    again, stats2 = generate_dataset(TINY, killed, seed=1)  # identical request: reused
    assert stats2.shards_written == 0 and again.num_pairs == full.num_pairs
