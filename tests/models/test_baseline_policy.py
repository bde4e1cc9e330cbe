"""The Table 2 imitation baselines `bc` / `dp` as evaluation policies, per robot."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cenav.errors import ConfigError
from cenav.eval.policies import build_policy
from cenav.expert.modes import decision_point_observation
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.policy import ExpertPolicy
from cenav.sim.observation import Observation


def _obs(n: int = 3) -> Observation:
    scan, state = decision_point_observation()
    scan, state = scan.expand(n, -1), state.expand(n, -1)
    z = torch.zeros(n, 3)
    return Observation(scan, state, z, z[:, :2], z, world=None, world_idx=torch.zeros(n, dtype=torch.long))  # type: ignore[arg-type]


def test_bc_for_go2_loads_its_checkpoint_and_gives_one_command_per_env(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))
    save_expert(tmp_path / "bc-go2.pt", build_expert("regression"), {"baseline": "bc", "robot": "go2"})
    policy = build_policy("bc", "go2")
    assert isinstance(policy, ExpertPolicy) and policy.kind == "regression"
    assert policy.act(_obs()).shape == (3, 3)


def test_dp_is_found_in_a_pretrain_folder_named_after_the_robot(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))
    save_expert(tmp_path / "dp-go2" / "expert.pt", build_expert("diffusion"), {"baseline": "dp", "robot": "go2"})
    policy = build_policy("dp", "go2")
    assert policy.kind == "diffusion"  # type: ignore[attr-defined]
    assert policy.act(_obs(2)).shape == (2, 3)


def test_missing_baseline_names_the_pretrain_command_that_creates_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))
    command = f"cenav-cli pretrain --baseline bc --robot spot --preset quick --out {tmp_path / 'bc-spot'}"
    with pytest.raises(ConfigError) as err:
        build_policy("bc", "spot")
    assert command in str(err.value)


def test_a_baseline_trained_for_another_robot_or_architecture_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))
    save_expert(tmp_path / "bc-spot.pt", build_expert("regression"), {"baseline": "bc", "robot": "go2"})
    with pytest.raises(ConfigError, match="trained for robot 'go2'"):
        build_policy("bc", "spot")
    save_expert(tmp_path / "dp-go2.pt", build_expert("regression"), {"baseline": "dp", "robot": "go2"})
    with pytest.raises(ConfigError, match="diffusion"):
        build_policy("dp", "go2")
    with pytest.raises(ConfigError, match="robodog"):
        build_policy("bc", "robodog")
