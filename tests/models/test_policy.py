"""ExpertPolicy: GE-only experts are reachable through the evaluation policy registry."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from cenav.errors import NotBuiltError
from cenav.eval.policies import build_policy
from cenav.expert.modes import decision_point_observation
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.policy import ExpertPolicy
from cenav.sim.observation import Observation


def _obs() -> Observation:
    scan, state = decision_point_observation()
    scan, state = scan.expand(3, -1), state.expand(3, -1)
    z = torch.zeros(3, 3)
    return Observation(scan, state, z, z[:, :2], z, world=None, world_idx=torch.zeros(3, dtype=torch.long))  # type: ignore[arg-type]


def test_checkpoint_path_builds_an_expert_policy_with_one_command_per_env(tmp_path: Path) -> None:
    path = save_expert(tmp_path / "expert.pt", build_expert("regression"))
    policy = build_policy(tmp_path, "ideal")  # a pretrain folder holding expert.pt
    assert isinstance(policy, ExpertPolicy) and policy.kind == "regression"
    cmd = policy.act(_obs())
    assert cmd.shape == (3, 3)
    assert isinstance(build_policy(path, "ideal"), ExpertPolicy)


def test_named_expert_without_a_trained_checkpoint_says_how_to_build_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CENAV_EXPERTS", str(tmp_path))
    with pytest.raises(NotBuiltError, match="cenav-cli pretrain --expert velflow"):
        build_policy("velflow", "ideal")
    save_expert(tmp_path / "velflow.pt", build_expert("velflow"))
    assert build_policy("velflow", "ideal").kind == "velflow"
