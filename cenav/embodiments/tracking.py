"""Tracking-error protocol of a low-level controller (paper appendix app:controllers).

The paper measures its controllers "following Radosavovic et al. 2024" and reports one number
per robot (Table tab:controller_details). This module fixes that protocol so that any plant,
built-in, user-defined or a future MuJoCo one, is measured the same way:

1. Each of `num_trials` trials starts from rest at the origin, heading 0.
2. It commands a piecewise-constant random body velocity: a new command every
   `segment` = 2 s for `duration` = 10 s (5 commands), each axis drawn uniformly in
   [f lo_i, f hi_i] with f = `command_fraction` = 0.6 of the robot's command range
   [lo_i, hi_i] (= [-f L_i, f L_i] for a symmetric limit L_i).
3. The ideal trajectory integrates the commands; the achieved trajectory integrates the
   plant's output velocity; both use the same SE(2) integrator at dt = 0.1 s
   (heading at the step's mid-point: yaw_m = yaw + vyaw dt / 2,
   x += (cos yaw_m vx - sin yaw_m vy) dt, y += (sin yaw_m vx + cos yaw_m vy) dt).
4. The trial's error is the time-averaged position distance
   e = (1/T) sum_t ||p_achieved(t) - p_ideal(t)|| over the T = 100 steps [m];
   the reported tracking error is the mean of e over trials.
5. The scale of the protocol: the error of a robot that never moves,
   e_rest = (1/T) sum_t ||p_ideal(t)|| (same commands). Under-tracking alone (a gain in
   [0, 1] on the commanded velocity) stays below it; a target above it needs motion off the
   commanded path: drift, or heading errors large enough to turn the path (docs/DESIGN.md
   "Table 3 on our robot models" measures which it takes for H1).

Commands and plant noise come from generators seeded by `seed`, so a result is
deterministic for a fixed seed. All trials run as one batch (num_envs = num_trials).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor

from cenav.embodiments.controller import make_plant
from cenav.embodiments.plant import Plant
from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError

__all__ = ["PAPER_TRACKING_ERROR", "TrackingProtocol", "TrackingResult", "tracking_error"]

# Tracking error of each robot's controller [m], Table tab:controller_details.
PAPER_TRACKING_ERROR: dict[str, float] = {
    "go2": 0.52,
    "spot": 0.97,
    "magicdog": 0.28,
    "h1": 1.56,
    "hummingbird": 0.20,
}


@dataclass(frozen=True)
class TrackingProtocol:
    """Command sequence and timing of the tracking-error protocol (module docstring).

    Attributes:
        duration: length of a trial [s].
        segment: time each random command is held [s].
        dt: control step [s] (SimParams.dt).
        command_fraction: commands are uniform in [-f L, f L] per axis [-].
    """

    duration: float = 10.0  # [s]
    segment: float = 2.0  # [s]
    dt: float = 0.1  # [s]
    command_fraction: float = 0.6  # [-]

    @property
    def num_steps(self) -> int:
        """Control steps per trial, T = duration / dt."""
        return round(self.duration / self.dt)

    @property
    def steps_per_segment(self) -> int:
        """Control steps each command is held, segment / dt."""
        return round(self.segment / self.dt)


@dataclass(frozen=True)
class TrackingResult:
    """Outcome of `tracking_error`.

    Attributes:
        robot: plant name.
        error_m: mean over trials of the time-averaged position error [m].
        final_error_m: mean over trials of the position error at the end of the trial [m].
        std_m: std over trials of the time-averaged error [m].
        rest_error_m: the same error of a robot that stays at rest, mean over trials [m]
            (module docstring, step 5).
        num_trials: number of trials.
        seed: seed of commands and plant.
        paper_m: the paper's value (Table tab:controller_details), None if not listed.
        protocol: the protocol used.
    """

    robot: str
    error_m: float
    final_error_m: float
    std_m: float
    rest_error_m: float
    num_trials: int
    seed: int
    paper_m: float | None
    protocol: TrackingProtocol

    @property
    def relative_error(self) -> float | None:
        """(error_m - paper_m) / paper_m, None without a paper value."""
        if self.paper_m is None:
            return None
        return (self.error_m - self.paper_m) / self.paper_m


def _integrate(pose: Tensor, velocity: Tensor, dt: float) -> Tensor:
    """One SE(2) step with mid-point heading. pose (N, 3) x, y, yaw; velocity (N, 3) body."""
    yaw_mid = pose[:, 2] + 0.5 * velocity[:, 2] * dt
    c, s = torch.cos(yaw_mid), torch.sin(yaw_mid)
    dx = (c * velocity[:, 0] - s * velocity[:, 1]) * dt
    dy = (s * velocity[:, 0] + c * velocity[:, 1]) * dt
    return pose + torch.stack([dx, dy, velocity[:, 2] * dt], dim=1)


def random_commands(
    lower: Tensor, upper: Tensor, num_trials: int, protocol: TrackingProtocol,
    generator: torch.Generator,
) -> Tensor:
    """Piecewise-constant command segments (S, num_trials, 3), uniform in f [lower, upper]
    per axis: f (c + (2u - 1) h), c = (lower + upper) / 2, h = (upper - lower) / 2
    (= (2u - 1) f L for a symmetric range (-L, L))."""
    num_segments = math.ceil(protocol.num_steps / protocol.steps_per_segment)
    u = torch.rand(num_segments, num_trials, 3, generator=generator, device=lower.device)
    centre, half = (lower + upper) / 2, (upper - lower) / 2
    return (2 * u - 1) * protocol.command_fraction * half + protocol.command_fraction * centre


def tracking_error(
    robot: RobotProfile | str | Path | Plant,
    num_trials: int = 256,
    seed: int = 0,
    protocol: TrackingProtocol = TrackingProtocol(),
    device: torch.device | str = "cpu",
) -> TrackingResult:
    """Measure a controller's tracking error with the protocol of the module docstring.

    Args:
        robot: a built-in name, a profile file path, a RobotProfile, or any Plant (its
            num_envs is then the number of trials and `num_trials` is ignored).
        num_trials: trials, run as one batch.
        seed: seeds the command generator (seed) and a constructed plant (seed + 1).
        protocol: timing and command range.
        device: torch device for a constructed plant and the integration.

    Returns:
        TrackingResult with error_m the mean time-averaged position error [m].
    """
    if protocol.steps_per_segment < 1 or protocol.num_steps < 1:
        raise ConfigError("tracking protocol needs duration >= segment >= dt > 0")
    if isinstance(robot, RobotProfile | str | Path):
        if num_trials < 1:
            raise ConfigError(f"num_trials must be >= 1, got {num_trials}")
        plant: Plant = make_plant(robot, num_trials, device=device, seed=seed + 1)
    else:
        plant = robot
    n = plant.num_envs
    lower, upper = plant.limits.bounds(device)
    generator = torch.Generator(device=torch.device(device)).manual_seed(seed)
    segments = random_commands(lower, upper, n, protocol, generator)
    plant.reset()
    ideal = torch.zeros(n, 3, device=device)
    achieved = torch.zeros(n, 3, device=device)
    error_sum = torch.zeros(n, device=device)
    rest_sum = torch.zeros(n, device=device)  # sum_t ||p_ideal(t)||: a robot that never moves
    error = error_sum
    for t in range(protocol.num_steps):  # loop over time; trials are batched
        command = segments[t // protocol.steps_per_segment]
        velocity = plant.step(command, protocol.dt).velocity.to(device)
        ideal = _integrate(ideal, command, protocol.dt)
        achieved = _integrate(achieved, velocity, protocol.dt)
        error = (achieved[:, :2] - ideal[:, :2]).norm(dim=1)
        error_sum = error_sum + error
        rest_sum = rest_sum + ideal[:, :2].norm(dim=1)
    per_trial = error_sum / protocol.num_steps
    return TrackingResult(
        robot=plant.name,
        error_m=float(per_trial.mean()),
        final_error_m=float(error.mean()),
        std_m=float(per_trial.std()) if n > 1 else 0.0,
        rest_error_m=float((rest_sum / protocol.num_steps).mean()),
        num_trials=n,
        seed=seed,
        paper_m=PAPER_TRACKING_ERROR.get(plant.name),
        protocol=protocol,
    )
