"""The policy registry: a static table of lazy factories that every process sees."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cenav import vocabulary
from cenav.errors import ConfigError
from cenav.eval.policies import (
    CHECKPOINT_LOADERS,
    NAMED_POLICIES,
    build_policy,
    checkpoint_kind,
    resolve_entry,
)
from cenav.models.baselines import BASELINES
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.encoder import EncoderParams
from cenav.models.expert import EXPERT_KINDS
from cenav.models.velflow import VelFlowParams
from cenav.rl.adapt import AdaptConfig, adapt
from cenav.rl.checkpoint import CHECKPOINT_FORMAT
from cenav.rl.env import EnvParams
from cenav.rl.ppo import PPOConfig
from cenav.rl.refiner import RefinerParams

ROOT = Path(__file__).resolve().parents[2]
ENC = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)


def tiny_refiner_run(folder: Path) -> Path:
    """An adapt run folder (checkpoints/last.pt + expert.pt beside it): one iteration of the
    library's own `adapt` on tiny worlds, guided by an untrained tiny VelFlow."""
    flow = save_expert(folder.parent / "flow.pt", build_expert("velflow", VelFlowParams(num_layers=2, hidden=32, encoder=ENC)))
    cfg = AdaptConfig(
        robot="go2", variant="cenav", expert=str(flow), iterations=1, num_envs=8, steps_per_iteration=4,
        validation_suite="", checkpoint_every=1, world_refresh_every=1,
        env=EnvParams(world_size=12.0, num_obstacles=15, num_worlds=2, goal_min_distance=4.0,
                      max_episode_steps=50, pairs_per_world=8),
        ppo=PPOConfig(num_epochs=1, num_minibatches=2),
        refiner=RefinerParams(encoder=ENC, actor_hidden=(16,), critic_hidden=(16,)),
    )
    adapt(cfg, folder)
    return folder


def test_every_registry_entry_names_an_importable_function() -> None:
    for target in (*NAMED_POLICIES.values(), *CHECKPOINT_LOADERS.values()):
        assert callable(resolve_entry(target)), target


def test_the_registry_knows_every_expert_kind_and_baseline_by_name_and_checkpoint() -> None:
    shipped = set(vocabulary.SHIPPED_EXPERTS)  # the shipped General Experts by name
    assert {f"ge-{k}" for k in EXPERT_KINDS} <= shipped
    assert set(EXPERT_KINDS) | set(BASELINES) | {"dwa"} | shipped == set(NAMED_POLICIES)
    assert set(EXPERT_KINDS) | {"refiner"} == set(CHECKPOINT_LOADERS)
    assert set(BASELINES.values()) <= set(CHECKPOINT_LOADERS)
    assert set(vocabulary.POLICIES) <= set(NAMED_POLICIES)  # every name the service offers


def test_the_registry_is_read_only() -> None:
    with pytest.raises(TypeError):
        NAMED_POLICIES["mine"] = "x:y"  # type: ignore[index]


def test_checkpoint_kind_reads_what_the_file_records(tmp_path: Path) -> None:
    run = tiny_refiner_run(tmp_path / "run")
    assert checkpoint_kind(run / "checkpoints" / "last.pt") == "refiner"
    assert checkpoint_kind(run / "checkpoints" / "expert.pt") == "velflow"
    assert CHECKPOINT_FORMAT == "cenav-refiner"
    bc = save_expert(tmp_path / "bc.pt", build_expert("regression"), {"baseline": "bc", "robot": "go2"})
    assert checkpoint_kind(bc) == "regression"
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="corrupt or unreadable"):
        checkpoint_kind(junk)


def test_a_foreign_torch_file_or_an_empty_folder_is_refused_by_name(tmp_path: Path) -> None:
    import torch

    torch.save({"weights": torch.zeros(2)}, tmp_path / "foreign.pt")
    with pytest.raises(ConfigError, match="not a CE-Nav checkpoint of a known kind"):
        build_policy(tmp_path / "foreign.pt", "go2")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="holds no checkpoint"):
        build_policy(tmp_path / "empty", "go2")
    with pytest.raises(ConfigError, match="unknown policy 'nope'"):
        build_policy("nope", "go2")


_CHILD = """
import json, sys
from cenav.eval.policies import build_policy
out = {}
for key in sys.argv[1:]:
    out[key] = type(build_policy(key, "go2")).__name__
out["cli_imported"] = any(m.startswith("cenav.cli") for m in sys.modules)
print(json.dumps(out))
"""


def test_a_fresh_process_importing_only_the_registry_builds_every_policy_kind(tmp_path: Path) -> None:
    """What a Ray worker does: no CLI module, no registration call, only the registry."""
    run = tiny_refiner_run(tmp_path / "run")
    pretrain_dir = tmp_path / "pretrain"
    save_expert(pretrain_dir / "expert.pt", build_expert("regression"))
    experts = tmp_path / "experts"
    save_expert(experts / "diffusion.pt", build_expert("diffusion"))
    save_expert(experts / "bc-go2.pt", build_expert("regression"), {"baseline": "bc", "robot": "go2"})
    keys = [str(run), str(run / "checkpoints" / "last.pt"), str(run / "checkpoints" / "expert.pt"),
            str(pretrain_dir), "diffusion", "bc", "dwa"]
    env = {**os.environ, "CENAV_EXPERTS": str(experts), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", _CHILD, *keys], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    built = json.loads(proc.stdout.strip().splitlines()[-1])
    assert built.pop("cli_imported") is False
    assert built == {
        str(run): "RefinerPolicy", str(run / "checkpoints" / "last.pt"): "RefinerPolicy",
        str(run / "checkpoints" / "expert.pt"): "ExpertPolicy", str(pretrain_dir): "ExpertPolicy",
        "diffusion": "ExpertPolicy", "bc": "ExpertPolicy", "dwa": "DWAPolicy",
    }
