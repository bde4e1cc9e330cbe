"""RobotProfile and ControllerParams: what a robot is to the navigation stack (docs/DESIGN.md §3).

A robot is its command limits, its collision radius and a parametric model of its low-level
controller (paper appendix app:controllers). `ControllerPlant` (controller.py) runs the
model; `profiles.py` loads and validates profiles from files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import Tensor

from cenav.embodiments.plant import Axes, VelocityLimits

__all__ = ["Axes", "ControllerParams", "RobotProfile", "TiltAxes"]


@dataclass(frozen=True)
class TiltAxes:
    """One number per body tilt angle (roll, pitch)."""

    roll: float
    pitch: float

    def as_tensor(self, device: torch.device | str = "cpu") -> Tensor:
        """(2,) float32 tensor (roll, pitch)."""
        return torch.tensor([self.roll, self.pitch], dtype=torch.float32, device=device)


_INF = math.inf


@dataclass(frozen=True)
class ControllerParams:
    """Parametric model of a robot's low-level velocity controller (pi_low, paper §3.1).

    The defaults describe an ideal tracker (no latency, no lag, no sway, no noise); the paper
    gives no controller parameters, so the built-in profiles are calibrated against the
    tracking errors of Table tab:controller_details (see cenav/embodiments/tracking.py).

    Per control step of dt seconds the model (ControllerPlant) does, per axis i:
        u(t)      = command issued at t - latency                         (delay line)
        target    = tracking_gain_i * u(t)                                 (steady-state ratio)
        dv        = (1 - exp(-h / time_constant_i)) * (target - v)         (first-order lag)
        v        += clip(dv, -accel_limit_i * h, accel_limit_i * h)        (acceleration limit)
    on sub-steps of h = dt / substeps, and reports the step-averaged v plus
        sway_i    = sway_amplitude_i * g * sin(2 pi f t + phase)  (vx at 2 f: stride pulses)
        noise_i   ~ Ornstein-Uhlenbeck, stationary std noise_std_i, correlation time tau_n
    with gait activity g = min(1, 2 ||v / limits||) and a random gait phase per env. Tilt:
        roll  = tilt_per_accel.roll  * (a_y + v_x * v_yaw) + sway_tilt.roll  * g * sin(phase_t)
        pitch = tilt_per_accel.pitch * (a_x - v_y * v_yaw) + sway_tilt.pitch * g * sin(2 phase_t)

    Attributes:
        latency: command latency [s]; fractional multiples of dt are resolved on sub-steps.
        time_constant: first-order response time constant per axis [s] (0 = instant).
        accel_limit: acceleration limit per axis [m/s^2, m/s^2, rad/s^2] (inf = none).
        tracking_gain: steady-state achieved / commanded velocity per axis [-].
        sway_amplitude: gait-induced velocity sway per axis [m/s, m/s, rad/s].
        gait_frequency: gait (stride) frequency of the sway [Hz].
        noise_std: stationary std of the velocity noise per axis [m/s, m/s, rad/s].
        noise_correlation_time: correlation time of the noise [s] (0 = white per step).
        tilt_per_accel: body tilt per unit acceleration (roll per lateral, pitch per forward)
            [rad / (m/s^2)].
        sway_tilt: gait-induced tilt amplitude (roll, pitch) [rad].
        roll_threshold: phi_th of P_stability [rad] (Table tab:reward_function_detailed).
        pitch_threshold: theta_th of P_stability [rad] (Table tab:reward_function_detailed).
        substeps: integration sub-steps per control step [-].
    """

    latency: float = 0.0  # [s]
    time_constant: Axes = field(default_factory=lambda: Axes(0.0, 0.0, 0.0))  # [s]
    accel_limit: Axes = field(default_factory=lambda: Axes(_INF, _INF, _INF))  # [m/s^2, rad/s^2]
    tracking_gain: Axes = field(default_factory=lambda: Axes(1.0, 1.0, 1.0))  # [-]
    sway_amplitude: Axes = field(default_factory=lambda: Axes(0.0, 0.0, 0.0))  # [m/s, rad/s]
    gait_frequency: float = 2.0  # [Hz]
    noise_std: Axes = field(default_factory=lambda: Axes(0.0, 0.0, 0.0))  # [m/s, rad/s]
    noise_correlation_time: float = 0.0  # [s]
    tilt_per_accel: TiltAxes = field(default_factory=lambda: TiltAxes(0.0, 0.0))  # [rad/(m/s^2)]
    sway_tilt: TiltAxes = field(default_factory=lambda: TiltAxes(0.0, 0.0))  # [rad]
    roll_threshold: float = 0.25  # [rad] phi_th, assumption (paper gives no value)
    pitch_threshold: float = 0.25  # [rad] theta_th, assumption (paper gives no value)
    substeps: int = 4  # [-]


@dataclass(frozen=True)
class RobotProfile:
    """A robot embodiment: limits, footprint radius and low-level controller model.

    Attributes:
        name: profile name, e.g. "go2".
        limits: command range per axis [m/s, m/s, rad/s]; its largest magnitudes are
            L_emb of paper app:scale.
        radius: collision radius of the footprint [m].
        controller: low-level controller model.
        source: where the numbers come from (specification citations, assumptions).
    """

    name: str
    limits: VelocityLimits
    radius: float  # [m]
    controller: ControllerParams = field(default_factory=ControllerParams)
    source: str = ""
