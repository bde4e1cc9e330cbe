"""ControllerPlant: a batched parametric model of a robot's low-level velocity controller."""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import Tensor

from cenav.embodiments.plant import Plant, PlantOutput
from cenav.embodiments.profiles import get_profile, load_profile
from cenav.embodiments.robot import RobotProfile

__all__ = ["ControllerPlant", "make_plant"]


class ControllerPlant:
    """Turns commanded body velocity into achieved motion, batched over num_envs.

    The model (latency, first-order lag, acceleration limits, tracking gain, gait sway,
    Ornstein-Uhlenbeck noise, roll/pitch) is stated in `ControllerParams`. All state is
    (num_envs, ...) tensors; randomness comes from one seeded torch.Generator, so two plants
    with the same seed and inputs produce identical outputs.

    Args:
        profile: the robot.
        num_envs: batch size E.
        device: torch device of state and outputs.
        seed: seed of the plant's generator (gait phases, noise).
    """

    def __init__(
        self,
        profile: RobotProfile,
        num_envs: int,
        device: torch.device | str = "cpu",
        seed: int = 0,
    ) -> None:
        c = profile.controller
        self.profile = profile
        self.name = profile.name
        self.limits = profile.limits
        self.radius = profile.radius
        self.num_envs = num_envs
        self.device = torch.device(device)
        self._generator = torch.Generator(device=self.device).manual_seed(seed)
        dev = self.device
        self._lo, self._hi = profile.limits.bounds(dev)  # command range (3,), (3,)
        # max(|lo|, hi) per axis, 1 on an absent axis (whose velocity is 0) for g below
        mag = profile.limits.as_tensor(dev)
        self._lim = torch.where(mag > 0, mag, torch.ones_like(mag))
        present = profile.limits.present
        self._present = None if all(present) else torch.tensor(present, device=dev)  # (3,) bool
        self._tau = c.time_constant.as_tensor(dev)
        self._accel = c.accel_limit.as_tensor(dev)
        self._gain = c.tracking_gain.as_tensor(dev)
        self._sway = c.sway_amplitude.as_tensor(dev)
        self._noise_std = c.noise_std.as_tensor(dev)
        self._tilt_gain = c.tilt_per_accel.as_tensor(dev)
        self._sway_tilt = c.sway_tilt.as_tensor(dev)
        sway = (c.sway_amplitude.vx, c.sway_amplitude.vy, c.sway_amplitude.vyaw)
        noise = (c.noise_std.vx, c.noise_std.vy, c.noise_std.vyaw)
        self._has_sway = c.gait_frequency > 0 and max(sway) > 0  # host-side, no device sync
        self._has_noise = max(noise) > 0
        self._dt: float | None = None
        self._offsets: list[int] = [0]
        self._history = torch.zeros(num_envs, 1, 3, device=dev)
        self._velocity = torch.zeros(num_envs, 3, device=dev)  # controller state v (E, 3)
        self._noise = torch.zeros(num_envs, 3, device=dev)  # OU noise state (E, 3)
        self._time = torch.zeros(num_envs, device=dev)  # time since reset (E,) [s]
        self._phase = torch.zeros(num_envs, device=dev)  # gait phase offset (E,) [rad]
        self.tilt = torch.zeros(num_envs, 2, device=dev)  # (E, 2) roll, pitch [rad]
        self.reset()

    # -- delay line -------------------------------------------------------------------------
    def _configure(self, dt: float) -> None:
        """Fix dt and the sub-step delay offsets: the command in effect at the mid-point of
        sub-step j was issued ceil((latency - (j + 1/2) h) / dt) steps ago, h = dt/substeps."""
        c = self.profile.controller
        h = dt / c.substeps
        self._offsets = [
            max(0, math.ceil((c.latency - (j + 0.5) * h) / dt - 1e-9)) for j in range(c.substeps)
        ]
        depth = max(self._offsets) + 1
        self._history = torch.zeros(self.num_envs, depth, 3, device=self.device)
        self._dt = dt

    def reset(self, mask: Tensor | None = None) -> None:
        """Robot at rest, command history and noise cleared, new gait phase, where `mask`
        (num_envs,) bool is true (all envs when None)."""
        if mask is None:
            mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        mask = mask.to(self.device)
        phase = 2 * math.pi * torch.rand(
            self.num_envs, generator=self._generator, device=self.device
        )
        m1, m2 = mask[:, None], mask[:, None, None]
        self._history = torch.where(m2, 0.0, self._history)
        self._velocity = torch.where(m1, 0.0, self._velocity)
        self._noise = torch.where(m1, 0.0, self._noise)
        self._time = torch.where(mask, 0.0, self._time)
        self._phase = torch.where(mask, phase, self._phase)
        self.tilt = torch.where(m1, 0.0, self.tilt)

    # -- dynamics ---------------------------------------------------------------------------
    def step(self, command: Tensor, dt: float) -> PlantOutput:
        """Advance one control step under `command` (num_envs, 3) [m/s, m/s, rad/s].

        Returns the step-averaged achieved velocity (num_envs, 3) and the tilt (num_envs, 2)
        at the end of the step. The command is clipped to [limits.lower, limits.upper] first;
        an axis the robot lacks (zero range) reports zero velocity. dt [s] must stay the
        same between resets of the whole batch (it fixes the delay line).
        """
        if self._dt is None or abs(dt - self._dt) > 1e-9:
            self._configure(dt)
        c = self.profile.controller
        cmd = torch.maximum(torch.minimum(command.to(self._velocity), self._hi), self._lo)
        # history[:, k] = command issued k steps ago
        self._history = torch.cat([cmd[:, None], self._history[:, :-1]], dim=1)
        h = dt / c.substeps
        # alpha = 1 - exp(-h / tau): exact first-order step for a held target (tau = 0 -> 1)
        alpha = torch.where(self._tau > 0, -torch.expm1(-h / self._tau.clamp_min(1e-9)), 1.0)
        dv_max = self._accel * h
        v0 = self._velocity
        v = v0
        v_sum = torch.zeros_like(v)
        for k in self._offsets:  # loop over sub-steps (time), not envs
            target = self._gain * self._history[:, k]
            dv = torch.maximum(torch.minimum(alpha * (target - v), dv_max), -dv_max)
            v = v + dv
            v_sum = v_sum + v
        self._velocity = v
        v_mean = v_sum / c.substeps
        # gait activity g = min(1, 2 ||v / limits||)
        activity = (2 * (v_mean / self._lim).norm(dim=1)).clamp(max=1.0)
        sway = self._sway_velocity(dt, activity)
        self._advance_noise(dt, c.noise_correlation_time)
        velocity = v_mean + sway + self._noise
        if self._present is not None:  # an axis the robot lacks: no motion, no sway, no noise
            velocity = torch.where(self._present, velocity, 0.0)
        self._time = self._time + dt
        self.tilt = self._tilt(v0, v, dt, activity)
        return PlantOutput(velocity=velocity, tilt=self.tilt)

    def _sway_velocity(self, dt: float, activity: Tensor) -> Tensor:
        """Step-average of the gait sway (E, 3): A_i * g * sin(n_i * 2 pi f t + phase), with
        n = (2, 1, 1) for (vx, vy, vyaw), averaged exactly over [t, t + dt]."""
        f = self.profile.controller.gait_frequency
        if not self._has_sway:
            return torch.zeros_like(self._velocity)
        n = torch.tensor([2.0, 1.0, 1.0], device=self.device)
        w = 2 * math.pi * f * n  # (3,) [rad/s]
        a0 = w * self._time[:, None] + n * self._phase[:, None]
        # mean of sin(a0 + w s) over s in [0, dt] = (cos a0 - cos(a0 + w dt)) / (w dt)
        mean_sin = (torch.cos(a0) - torch.cos(a0 + w * dt)) / (w * dt)
        return self._sway * activity[:, None] * mean_sin

    def _advance_noise(self, dt: float, correlation_time: float) -> None:
        """OU noise: n <- rho n + sqrt(1 - rho^2) sigma eps, rho = exp(-dt / tau_n)."""
        if not self._has_noise:
            return
        rho = math.exp(-dt / correlation_time) if correlation_time > 0 else 0.0
        eps = torch.randn(
            self.num_envs, 3, generator=self._generator, device=self.device
        )
        self._noise = rho * self._noise + math.sqrt(1 - rho * rho) * self._noise_std * eps

    def _tilt(self, v0: Tensor, v1: Tensor, dt: float, activity: Tensor) -> Tensor:
        """Roll/pitch (E, 2) from body acceleration plus gait sway (ControllerParams)."""
        a = (v1 - v0) / dt
        a_lat = a[:, 1] + v1[:, 0] * v1[:, 2]  # a_y + v_x * v_yaw (centripetal)
        a_fwd = a[:, 0] - v1[:, 1] * v1[:, 2]  # a_x - v_y * v_yaw
        f = self.profile.controller.gait_frequency
        phase_t = 2 * math.pi * f * self._time + self._phase
        roll = self._tilt_gain[0] * a_lat + self._sway_tilt[0] * activity * torch.sin(phase_t)
        pitch = self._tilt_gain[1] * a_fwd + self._sway_tilt[1] * activity * torch.sin(2 * phase_t)
        return torch.stack([roll, pitch], dim=1)


def make_plant(
    robot: str | Path | RobotProfile,
    num_envs: int,
    device: torch.device | str = "cpu",
    seed: int = 0,
) -> Plant:
    """A plant for `robot`: a built-in name ("go2"), a RobotProfile, or a YAML/JSON file path.

    "ideal" gives the IdealPlant (perfect tracker with the expert's limits). Raises
    ConfigError for an unknown name or an invalid profile file.
    """
    if isinstance(robot, RobotProfile):
        profile = robot
    elif isinstance(robot, Path):
        profile = load_profile(robot)
    else:
        if robot == "ideal":
            from cenav.embodiments.ideal import IdealPlant

            return IdealPlant(num_envs, device=device)
        profile = get_profile(robot)
    return ControllerPlant(profile, num_envs, device=device, seed=seed)
