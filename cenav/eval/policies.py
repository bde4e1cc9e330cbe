"""Policy registry for evaluation: a name or a checkpoint path -> a batched `Policy`.

The registry is static data. Every entry is a "module:function" string that is imported
with importlib only when it is used, so every process — the CLI, a Ray worker, a test's
subprocess — sees the same table without importing anything first:

- `NAMED_POLICIES`: policy name -> factory(name, profile, device) -> Policy
  ("dwa"; the GE-only experts "velflow" / "regression" / "diffusion" read from
  $CENAV_EXPERTS; the Table 2 baselines "bc" / "dp" trained per robot).
- `CHECKPOINT_LOADERS`: checkpoint kind -> loader(path, profile, device) -> Policy.
  The kind is what the file records (`checkpoint_kind`): "refiner" for a stage-2
  checkpoint (`format == "cenav-refiner"`, cenav.rl.checkpoint), else the expert's
  `kind` (cenav.models.checkpoint; the bc / dp baselines are regression / diffusion
  experts).

A new policy is one more line in a table here, never an import side effect.
"""

from __future__ import annotations

import importlib
import pickle
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Final

from cenav.embodiments.profiles import resolve_profile
from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError
from cenav.policy import Policy

__all__ = [
    "CHECKPOINT_LOADERS",
    "NAMED_POLICIES",
    "CheckpointLoader",
    "PolicyFactory",
    "build_policy",
    "checkpoint_file",
    "checkpoint_kind",
    "dwa_policy",
    "resolve_entry",
    "resolve_profile",
]

# factory(policy name, robot profile or None for the ideal agent, device) -> Policy
PolicyFactory = Callable[[str, RobotProfile | None, str], Policy]
# loader(checkpoint file, robot profile or None, device) -> Policy
CheckpointLoader = Callable[[Path, RobotProfile | None, str], Policy]

NAMED_POLICIES: Final[Mapping[str, str]] = MappingProxyType({
    "dwa": "cenav.eval.policies:dwa_policy",
    "velflow": "cenav.models.policy:named_expert_policy",
    "regression": "cenav.models.policy:named_expert_policy",
    "diffusion": "cenav.models.policy:named_expert_policy",
    "ge-velflow": "cenav.models.policy:shipped_expert_policy",
    "ge-regression": "cenav.models.policy:shipped_expert_policy",
    "ge-diffusion": "cenav.models.policy:shipped_expert_policy",
    "ge-velflow-dagger": "cenav.models.policy:shipped_expert_policy",
    "ge-velflow-dagger-states": "cenav.models.policy:shipped_expert_policy",
    "bc": "cenav.models.policy:baseline_policy",
    "dp": "cenav.models.policy:baseline_policy",
})
CHECKPOINT_LOADERS: Final[Mapping[str, str]] = MappingProxyType({
    "refiner": "cenav.rl.policy:refiner_checkpoint_policy",
    "velflow": "cenav.models.policy:expert_checkpoint_policy",
    "regression": "cenav.models.policy:expert_checkpoint_policy",
    "diffusion": "cenav.models.policy:expert_checkpoint_policy",
})
# what a folder may hold, in order: an adapt run folder, then a pretrain folder
_FOLDER_CHECKPOINTS = (Path("checkpoints") / "last.pt", Path("expert.pt"))
_REFINER_FORMAT = "cenav-refiner"  # cenav.rl.checkpoint.CHECKPOINT_FORMAT (tested equal)


def dwa_policy(name: str, profile: RobotProfile | None, device: str) -> Policy:
    """The DWA baseline with the parameters tuned to `profile` (None: the ideal agent)."""
    from cenav.expert.dwa import DWAPolicy
    from cenav.expert.dwa_tuning import dwa_params_for

    return DWAPolicy(dwa_params_for(profile), None if profile is None else profile.limits)


def resolve_entry(target: str) -> Callable[..., Policy]:
    """The function named by a registry entry "package.module:function" (imported now)."""
    module_name, _, attr = target.partition(":")
    module = importlib.import_module(module_name)
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ConfigError(f"policy registry entry {target!r} names no function")
    return fn  # type: ignore[no-any-return]


def checkpoint_file(path: Path) -> Path:
    """The checkpoint meant by `path`: the file itself, or for a folder its
    `checkpoints/last.pt` (adapt run) or `expert.pt` (pretrain). ConfigError if none."""
    if path.is_file():
        return path
    if path.is_dir():
        for rel in _FOLDER_CHECKPOINTS:
            if (path / rel).is_file():
                return path / rel
        raise ConfigError(f"folder '{path}' holds no checkpoint ({' or '.join(map(str, _FOLDER_CHECKPOINTS))})")
    raise ConfigError(f"checkpoint '{path}' does not exist")


def checkpoint_kind(path: Path) -> str:
    """The kind a checkpoint file records: "refiner", or the expert kind ("velflow",
    "regression", "diffusion"). Reads the file with `weights_only=True` (no pickled code).
    Raises ConfigError for unreadable files and files of no known kind."""
    import torch

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"checkpoint '{path}' is corrupt or unreadable: {exc}") from exc
    if isinstance(payload, dict):
        if payload.get("format") == _REFINER_FORMAT:
            return "refiner"
        kind = payload.get("kind")
        if isinstance(kind, str) and kind in CHECKPOINT_LOADERS and "state_dict" in payload:
            return kind
    raise ConfigError(
        f"'{path}' is not a CE-Nav checkpoint of a known kind ({', '.join(CHECKPOINT_LOADERS)})"
    )


def build_policy(name_or_path: str | Path, robot: str | Path | RobotProfile, device: str = "cpu") -> Policy:
    """Policy `name_or_path` for `robot`: a name of `NAMED_POLICIES`, or a checkpoint (file
    or run folder) whose recorded kind has a loader in `CHECKPOINT_LOADERS`.

    Raises:
        ConfigError: unknown name, missing path, or a file of no known checkpoint kind.
    """
    profile = resolve_profile(robot)
    key = str(name_or_path)
    if key in NAMED_POLICIES:
        return resolve_entry(NAMED_POLICIES[key])(key, profile, device)
    path = Path(key)
    if not path.exists():
        raise ConfigError(
            f"unknown policy '{key}' (known: {', '.join(sorted(NAMED_POLICIES))}; or a checkpoint path)"
        )
    file = checkpoint_file(path)
    return resolve_entry(CHECKPOINT_LOADERS[checkpoint_kind(file)])(file, profile, device)
