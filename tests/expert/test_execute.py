"""Which command drives the agent while expert data is recorded (`execute`, docs/DESIGN.md §3)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.expert.dataset import ShardedDataset
from cenav.expert.dwa import DWAPlan
from cenav.expert.generate import (
    PRESETS,
    executed_command,
    generate_dataset,
    robot_dwa_params,
    rollout_shard,
)
from cenav.expert.pretrain import PretrainConfig

TINY = PRESETS["tiny"]


def _plan(keep: list[list[bool]]) -> DWAPlan:
    """A plan of E envs x C candidates whose candidate c of env e is (e, c, 0)."""
    k = torch.tensor(keep)
    E, C = k.shape
    cand = torch.stack(torch.meshgrid(torch.arange(E), torch.arange(C), indexing="ij"), -1).float()
    cand = torch.cat([cand, torch.zeros(E, C, 1)], -1)
    best = torch.full((E, 3), -1.0)
    return DWAPlan(best=best, candidates=cand, scores=k.float(), keep=k, admissible=k)


def test_kept_execution_draws_only_kept_candidates_uniformly_and_falls_back_to_best() -> None:
    plan = _plan([[True, False, True, False], [False, False, False, False], [False, True, False, False]])
    gen = torch.Generator().manual_seed(0)
    picks = torch.stack([executed_command(plan, "kept", gen) for _ in range(2000)])  # (N, E, 3)
    env0 = picks[:, 0, 1]
    assert set(env0.tolist()) == {0.0, 2.0}  # only kept columns
    assert abs(float((env0 == 0).float().mean()) - 0.5) < 0.05  # uniform over the kept set
    assert (picks[:, 1] == -1.0).all()  # nothing kept: DWA's best
    assert (picks[:, 2, 1] == 1.0).all()  # one kept: that one
    assert torch.equal(executed_command(plan, "best", gen), plan.best)


def test_kept_execution_is_reproducible_and_differs_from_argmax_rollouts() -> None:
    dwa = robot_dwa_params("ideal")
    a = rollout_shard(TINY, dwa, 3)  # labels "kept": a kept candidate executed
    b = rollout_shard(TINY, dwa, 3, execute="kept")
    best = rollout_shard(TINY, dwa, 3, execute="best")
    assert (a.state == b.state).all() and (a.action == b.action).all()  # same seed, same data
    assert a.state.shape != best.state.shape or not (a.state == best.state).all()


def test_the_manifest_records_kept_execution_and_refuses_mixing(tmp_path: Path, tiny_dataset: Path) -> None:
    assert ShardedDataset(tiny_dataset).params["execute"] == "kept"  # the default of a kept-label dataset
    ds, _ = generate_dataset(TINY, tmp_path / "argmax", seed=0, execute="best")
    assert "execute" not in ds.params  # argmax datasets (all made before the option) keep their manifest
    with pytest.raises(ConfigError, match="other parameters"):
        generate_dataset(TINY, tmp_path / "argmax", seed=0)  # the default (kept) on an argmax dataset
    assert PretrainConfig().execution == "kept" and PretrainConfig.for_baseline("bc", "go2").execution == "best"


def test_a_bad_execute_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="execute must be one of"):
        generate_dataset(TINY, tmp_path / "x", execute="random")
    with pytest.raises(ConfigError, match="execute must be one of"):
        PretrainConfig(preset="tiny", execute="random").validate()
