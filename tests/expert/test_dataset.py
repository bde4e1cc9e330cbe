"""Expert dataset storage: round trip, multi-action states, resume, corruption, reuse."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cenav.errors import ConfigError
from cenav.expert.dataset import DatasetWriter, ShardedDataset


def _shard(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n states, state i carries (i % 3) + 1 actions; action = (i, j, 0) identifies it."""
    rng = np.random.default_rng(seed)
    scan = rng.uniform(0, 4, (n, 144)).astype(np.float16)
    state = rng.normal(size=(n, 7)).astype(np.float32)
    state[:, 0] = np.arange(n) + 1000 * seed  # state id
    counts = np.arange(n) % 3 + 1
    owner = np.repeat(np.arange(n), counts)
    j = np.concatenate([np.arange(c) for c in counts] + [np.zeros(0, dtype=np.int64)])
    action = np.stack([owner + 1000 * seed, j, np.zeros_like(j)], 1).astype(np.float32)
    return scan, state, action, owner.astype(np.int32)


PARAMS = {"preset": {"name": "t", "num_pairs": 10}, "seed": 0}


def test_round_trip_streams_every_pair_once_with_its_own_state(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "d", PARAMS)
    shards = [_shard(50, s) for s in (1, 2, 3)]
    for s, arr in enumerate(shards, start=1):
        w.write_shard(*arr, seed=s)
    w.finish()
    ds = ShardedDataset(tmp_path / "d")
    assert ds.num_pairs == sum(len(a[2]) for a in shards) and ds.num_states == 150
    seen = []
    for batch in ds.batches(batch_size=16, seed=0, mix=2, drop_last=False):
        assert batch.scan.dtype == torch.float16 and batch.scan.shape[1] == 144
        # every action was stored with the id of its state: pairs stay aligned
        torch.testing.assert_close(batch.action[:, 0], batch.state[:, 0])
        seen += [tuple(r) for r in batch.action[:, :2].tolist()]
    assert len(seen) == ds.num_pairs == len(set(seen))


def test_one_state_carries_several_actions(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "d", PARAMS)
    w.write_shard(*_shard(30, 1), seed=1)
    ds = ShardedDataset(tmp_path / "d")
    a = ds.shard(0)
    counts = np.bincount(a.action_state, minlength=30)
    np.testing.assert_array_equal(counts, np.arange(30) % 3 + 1)


def test_batches_are_shuffled_and_reproducible(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "d", PARAMS)
    for s in (1, 2):
        w.write_shard(*_shard(40, s), seed=s)
    ds = ShardedDataset(tmp_path / "d")
    a = torch.cat([b.action for b in ds.batches(8, seed=5)])
    b = torch.cat([b.action for b in ds.batches(8, seed=5)])
    c = torch.cat([b.action for b in ds.batches(8, seed=6)])
    torch.testing.assert_close(a, b)
    assert not torch.equal(a, c)
    assert (a[1:, 0] < a[:-1, 0]).any()  # not in storage order


def test_state_weighting_visits_each_state_once_with_one_of_its_own_pairs(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path / "d", PARAMS)
    for s in (1, 2):
        scan, state, action, owner = _shard(60, s)
        perm = np.random.default_rng(s).permutation(len(owner))  # pairs not grouped by state
        w.write_shard(scan, state, action[perm], owner[perm], seed=s)
    ds = ShardedDataset(tmp_path / "d")
    firsts = []
    for epoch in range(60):
        rows = torch.cat([torch.cat([b.state[:, :1], b.action[:, :2]], 1)
                          for b in ds.batches(7, seed=epoch, drop_last=False, weighting="states")])
        torch.testing.assert_close(rows[:, 0], rows[:, 1])  # the pair belongs to its state
        assert sorted(rows[:, 0].tolist()) == sorted(float(i + 1000 * s) for s in (1, 2) for i in range(60))
        firsts.append(rows[rows[:, 0] == 1002.0, 2])  # state 2 of shard 1 keeps 3 commands: j = 0, 1, 2
    assert sorted(set(torch.cat(firsts).tolist())) == [0.0, 1.0, 2.0]
    # pair weighting visits state 2's three pairs each epoch; state weighting one of them
    assert sum(int((b.state[:, 0] == 1002.0).sum()) for b in ds.batches(7, seed=0, drop_last=False)) == 3
    with pytest.raises(ConfigError, match="weighting"):
        next(ds.batches(7, seed=0, weighting="actions"))


def test_resume_after_kill_keeps_complete_shards_and_drops_the_partial_one(tmp_path: Path) -> None:
    root = tmp_path / "d"
    w = DatasetWriter(root, PARAMS)
    w.write_shard(*_shard(20, 1), seed=1)
    (root / "shard_00001.tmp").mkdir()  # a kill in the middle of shard 1
    (root / "shard_00001.tmp" / "scan.npy").write_bytes(b"partial")
    w2 = DatasetWriter(root, PARAMS)
    assert len(w2.shards) == 1 and not (root / "shard_00001.tmp").exists()
    w2.write_shard(*_shard(20, 2), seed=2)
    assert [s.name for s in ShardedDataset(root).shards] == ["shard_00000", "shard_00001"]


def test_other_parameters_are_refused_unless_overwrite(tmp_path: Path) -> None:
    root = tmp_path / "d"
    DatasetWriter(root, PARAMS).write_shard(*_shard(10, 1), seed=1)
    other = {**PARAMS, "seed": 1}
    with pytest.raises(ConfigError, match=r"other parameters.*seed"):
        DatasetWriter(root, other)
    w = DatasetWriter(root, other, overwrite=True)
    assert w.shards == []
    assert len(DatasetWriter(root, other).shards) == 0  # identical params: reused


def test_corrupt_or_empty_shard_is_a_config_error(tmp_path: Path) -> None:
    root = tmp_path / "d"
    w = DatasetWriter(root, PARAMS)
    w.write_shard(*_shard(10, 1), seed=1)
    path = root / "shard_00000" / "action.npy"
    data = bytearray(path.read_bytes())
    data[-1] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="corrupt"):
        ShardedDataset(root)
    path.write_bytes(b"\x93NUMPY")  # truncated
    with pytest.raises(ConfigError, match="corrupt"):
        ShardedDataset(root, verify=False)
    root2 = tmp_path / "e"
    w2 = DatasetWriter(root2, PARAMS)
    empty = _shard(0, 1)
    w2.write_shard(*empty, seed=1)
    with pytest.raises(ConfigError, match="empty"):
        ShardedDataset(root2)
    with pytest.raises(ConfigError, match="not an expert dataset"):
        ShardedDataset(tmp_path / "nothing")
