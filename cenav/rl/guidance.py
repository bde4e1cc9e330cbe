"""Expert guidance of stage 2: the λ curriculum, the embodiment scale and L_guide.

References: CE-Nav paper §3.4.2, eq. eq:guide_loss, eq. eq:total_loss, the λ curriculum, and
Appendix app:scale eq. eq:scale_definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from cenav.embodiments.ideal import DWA_LIMITS
from cenav.embodiments.plant import VelocityLimits
from cenav.errors import ConfigError

__all__ = [
    "PAPER_DECAY_END",
    "PAPER_DECAY_START",
    "LambdaSchedule",
    "guidance_loss",
    "guidance_scale",
]

PAPER_DECAY_START = 1000  # [iterations] λ = 0.5 for 0-1k (paper §3.4.2)
PAPER_DECAY_END = 5000  # [iterations] λ decays 0.5 -> 0.05 over 1k-5k (paper §3.4.2)
_SHORT_RUN = 10_000  # runs shorter than this scale the breakpoints with their budget


@dataclass(frozen=True)
class LambdaSchedule:
    """Guidance weight λ(iteration) of eq. eq:total_loss (paper §3.4.2 curriculum).

    λ = start for i <= decay_start; λ = start * (end/start)^((i - decay_start) /
    (decay_end - decay_start)) for decay_start < i < decay_end; λ = end afterwards.
    A static schedule (the λ = 0.5 ablation) has start == end.
    """

    start: float = 0.5  # paper §3.4.2 initial phase
    end: float = 0.05  # paper §3.4.2 final phase
    decay_start: int = PAPER_DECAY_START  # [iterations]
    decay_end: int = PAPER_DECAY_END  # [iterations]

    def __post_init__(self) -> None:
        if self.start < 0 or self.end < 0:
            raise ConfigError(f"λ must be >= 0, got start={self.start}, end={self.end}")
        if self.end > 0 and self.start == 0:
            raise ConfigError("λ schedule: start=0 with end>0 is not an exponential decay")
        if not 0 <= self.decay_start <= self.decay_end:
            raise ConfigError(
                f"λ schedule needs 0 <= decay_start <= decay_end, got {self.decay_start}, {self.decay_end}"
            )

    @classmethod
    def for_budget(cls, planned_iterations: int, start: float = 0.5, end: float = 0.05) -> LambdaSchedule:
        """The paper's curriculum fitted to a run of `planned_iterations` iterations N.

        Rule: N >= 10k keeps the paper's breakpoints (1k, 5k); a shorter run uses
        (round(0.1 N), round(0.5 N)) so it still passes all three phases.
        """
        if planned_iterations <= 0:
            raise ConfigError(f"planned iterations must be > 0, got {planned_iterations}")
        if planned_iterations >= _SHORT_RUN:
            return cls(start, end, PAPER_DECAY_START, PAPER_DECAY_END)
        return cls(start, end, round(0.1 * planned_iterations), round(0.5 * planned_iterations))

    @classmethod
    def static(cls, value: float) -> LambdaSchedule:
        """Constant λ (ablation CE-Nav_{λ=0.5}, Table tab:ablation_results)."""
        return cls(value, value, 0, 0)

    def __call__(self, iteration: int) -> float:
        """λ at `iteration` (0-based)."""
        if iteration <= self.decay_start or self.start == self.end:
            return self.start
        if iteration >= self.decay_end:
            return self.end
        frac = (iteration - self.decay_start) / (self.decay_end - self.decay_start)
        return self.start * math.exp(frac * math.log(self.end / self.start))


def guidance_scale(embodiment: VelocityLimits, expert: VelocityLimits = DWA_LIMITS) -> float:
    """scale = min over the robot's axes i of v_emb^i / v_dwa^i (eq. eq:scale_definition).

    Appendix app:scale with the expert limits of Table tab:dwa_params (1.5 m/s, 1.5 m/s,
    1.57 rad/s). For a (min, max) range v_emb^i is its largest magnitude max(|min|, max),
    the paper's "max forward/backward velocity" (ours: the paper has symmetric limits
    only). An axis the robot lacks (zero range, e.g. vy of a differential-drive base) is
    left out of the min: a zero there would zero the whole guidance; its guide target is
    clipped to 0 by `guidance_loss` instead.

    Raises:
        ConfigError: the robot has no axis with a non-zero range.
    """
    ratios = [
        emb / exp
        for emb, exp, present in zip((embodiment.vx, embodiment.vy, embodiment.vyaw),
                                     (expert.vx, expert.vy, expert.vyaw), embodiment.present,
                                     strict=True)
        if present
    ]
    if not ratios:
        raise ConfigError(f"guidance scale: {embodiment} has no axis to move on")
    return min(ratios)


def guidance_loss(mean_command: Tensor, v_ref: Tensor, scale: float,
                  limits: Tensor | None = None) -> Tensor:
    """L_guide = E_envs ||π_refiner(s_guided) - clip(scale * v_ref, lo, hi)||^2 (eq. eq:guide_loss).

    Both in PHYSICAL units (m/s, m/s, rad/s): `mean_command` is the refiner's mean command
    lo + (hi - lo) E[v_norm], `v_ref` the expert's sample. With `limits` the target is
    clipped to the robot's range [lo, hi] (ours): one scalar scale cannot keep scale * v_ref
    inside an asymmetric or zero range (app:scale's purpose); for a symmetric range and
    |v_ref| within the expert limits the clip changes nothing.

    Args: mean_command: (N, 3); v_ref: (N, 3); limits: (2, 3) rows [lo; hi] or None.
    Returns a scalar.
    """
    target = scale * v_ref
    if limits is not None:
        target = torch.maximum(torch.minimum(target, limits[1]), limits[0])
    return (mean_command - target).square().sum(dim=-1).mean()
