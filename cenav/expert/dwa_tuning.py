"""DWA tuned to a robot (paper §4 Main Results: "carefully tuned dynamics parameters to
match the Go2 robot")."""

from __future__ import annotations

import math
from dataclasses import replace

from cenav.embodiments.robot import RobotProfile
from cenav.expert.dwa import DWAParams

__all__ = ["DWA_SAFETY_MARGIN", "dwa_params_for"]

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
