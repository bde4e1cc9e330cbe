"""Policy registry for evaluation: a name (or checkpoint path) -> a batched `Policy`.

`build_policy("dwa", robot, device)` gives the DWA baseline tuned to the robot. Other
modules add entries without touching this logic:

    from cenav.eval.policies import register_policy, register_checkpoint_loader
    register_policy("velflow", lambda robot, device: ...)
    register_checkpoint_loader(lambda path, robot, device: ... or None)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError
from cenav.expert.dwa import DWAParams, DWAPolicy
from cenav.policy import Policy

__all__ = [
    "CHECKPOINT_LOADERS",
    "DWA_SAFETY_MARGIN",
    "POLICIES",
    "PolicyFactory",
    "build_policy",
    "dwa_params_for",
    "register_checkpoint_loader",
    "register_policy",
    "resolve_profile",
]

# factory(robot profile, or None for the ideal agent; device) -> Policy
PolicyFactory = Callable[[RobotProfile | None, str], Policy]
# loader(checkpoint path, robot profile | None, device) -> Policy, or None if not its format
CheckpointLoader = Callable[[Path, RobotProfile | None, str], Policy | None]


def resolve_profile(robot: str | Path | RobotProfile) -> RobotProfile | None:
    """The robot's profile (None for "ideal", the expert's circular agent); ConfigError on an
    unknown name or invalid file."""
    from cenav.embodiments.profiles import get_profile, load_profile

    if isinstance(robot, RobotProfile):
        return robot
    if isinstance(robot, Path):
        return load_profile(robot)
    if robot == "ideal":
        return None
    return get_profile(robot)


# [m] added to the robot radius when DWA is tuned to a robot: covers the lag and noise of
# its controller, which the constant-velocity rollouts do not model (ours; measured on the
# quick suite with Go2: 0.1 -> SR_100 0.3, 0.2 -> 0.4, 0 -> collisions everywhere).
DWA_SAFETY_MARGIN = 0.1


def dwa_params_for(profile: RobotProfile | None, safety_margin: float = DWA_SAFETY_MARGIN) -> DWAParams:
    """DWA "tuned to the robot" (paper §4 Main Results): radius = robot radius +
    `safety_margin`, and its controller's acceleration limits where finite (linear: min over
    vx, vy, used both for speeding up and slowing down; yaw: vyaw). None -> Table
    tab:dwa_params as is (the 0.2 m ideal agent)."""
    params = DWAParams()
    if profile is None:
        return params
    acc = profile.controller.accel_limit
    lin = min(acc.vx, acc.vy)
    params = replace(params, robot_radius=profile.radius + safety_margin)
    if math.isfinite(lin):
        params = replace(params, max_accel=lin, min_accel=-lin)
    if math.isfinite(acc.vyaw):
        params = replace(params, max_delta_yaw_rate=acc.vyaw, min_delta_yaw_rate=-acc.vyaw)
    return params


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
