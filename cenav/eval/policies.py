"""Policy registry for evaluation: a name (or checkpoint path) -> a batched `Policy`.

`build_policy("dwa", robot, device)` gives the DWA baseline tuned to the robot. Other
modules add entries without touching this logic:

    from cenav.eval.policies import register_policy, register_checkpoint_loader
    register_policy("velflow", lambda robot, device: ...)
    register_checkpoint_loader(lambda path, robot, device: ... or None)
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from cenav.embodiments.profiles import resolve_profile
from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError
from cenav.expert.dwa import DWAPolicy
from cenav.expert.dwa_tuning import dwa_params_for
from cenav.policy import Policy

__all__ = [
    "CHECKPOINT_LOADERS",
    "POLICIES",
    "PolicyFactory",
    "build_policy",
    "register_checkpoint_loader",
    "register_policy",
    "resolve_profile",
]

# factory(robot profile, or None for the ideal agent; device) -> Policy
PolicyFactory = Callable[[RobotProfile | None, str], Policy]
# loader(checkpoint path, robot profile | None, device) -> Policy, or None if not its format
CheckpointLoader = Callable[[Path, RobotProfile | None, str], Policy | None]


def _dwa(profile: RobotProfile | None, device: str) -> Policy:
    return DWAPolicy(dwa_params_for(profile), None if profile is None else profile.limits)


POLICIES: dict[str, PolicyFactory] = {"dwa": _dwa}
CHECKPOINT_LOADERS: list[CheckpointLoader] = []


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Add (or replace) a named policy factory."""
    POLICIES[name] = factory


def register_checkpoint_loader(loader: CheckpointLoader) -> None:
    """Add a loader tried, in order, on policy arguments that are existing files/folders."""
    CHECKPOINT_LOADERS.append(loader)


def build_policy(name_or_path: str | Path, robot: str | Path | RobotProfile, device: str = "cpu") -> Policy:
    """Policy `name_or_path` for `robot`: a registered name, or a checkpoint path that one of
    the registered loaders accepts. Raises ConfigError otherwise."""
    profile = resolve_profile(robot)
    key = str(name_or_path)
    if key in POLICIES:
        return POLICIES[key](profile, device)
    path = Path(key)
    if path.exists():
        for loader in CHECKPOINT_LOADERS:
            policy = loader(path, profile, device)
            if policy is not None:
                return policy
        raise ConfigError(f"no loader accepts the checkpoint '{key}'")
    raise ConfigError(f"unknown policy '{key}' (known: {', '.join(sorted(POLICIES))}; or a checkpoint path)")
