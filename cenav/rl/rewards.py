"""Stage-2 reward terms of Table tab:reward_function_detailed, each a batched function.

Every term is computed from the motion the robot ACHIEVED (the plant's output), not from
the command (paper §3.4.1 "Reward Function"). All functions take (num_envs, ...) tensors and
return (num_envs,) float32 tensors of the raw (unweighted) term; `RewardWeights` holds the
table's weights and `compute_rewards` returns the weighted terms and their sum.

References: CE-Nav paper, §3.4.1 and Appendix app:reward_details, Table
tab:reward_function_detailed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import torch
from torch import Tensor

__all__ = [
    "RewardFn",
    "RewardInputs",
    "RewardParams",
    "RewardWeights",
    "compute_rewards",
    "forward_clearance_weight",
    "p_collision",
    "p_linear_smooth",
    "p_stability",
    "p_yaw_smooth",
    "r_checkpoint",
    "r_distance",
    "r_goal",
    "r_heading",
    "r_safety",
]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (Table tab:reward_function_detailed, column "Weight").

    Penalties carry their negative sign here, so total = sum_k weight_k * term_k.
    """

    distance: float = 1.0  # Table tab:reward_function_detailed, R_distance
    checkpoint: float = 10.0  # Table tab:reward_function_detailed, R_checkpoint
    heading: float = 1.0  # Table tab:reward_function_detailed, R_heading
    goal: float = 1.0  # Table tab:reward_function_detailed, R_goal (sparse)
    linear_smooth: float = -0.5  # Table tab:reward_function_detailed, P_linear_smooth
    yaw_smooth: float = -0.01  # Table tab:reward_function_detailed, P_yaw_smooth
    stability: float = -1.0  # Table tab:reward_function_detailed, P_stability
    safety: float = 1.0  # Table tab:reward_function_detailed, R_safety
    collision: float = -1.0  # Table tab:reward_function_detailed, P_collision (sparse)

    def as_dict(self) -> dict[str, float]:
        """Weights by term name."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class RewardParams:
    """Constants inside the reward terms (where the paper is silent, our choice is stated).

    Attributes:
        checkpoint_period: R_checkpoint is paid every this many env steps (Table
            tab:reward_function_detailed: 500).
        goal_bonus: R_goal = goal_bonus * d_0 (Table tab:reward_function_detailed: 50).
        collision_penalty: P_collision magnitude (Table tab:reward_function_detailed: 50).
        clearance_distance: w_clearance = clip(d_fwd / clearance_distance, 0, 1) [m]; our
            choice (the paper only says w_clearance in [0, 1] from the forward LiDAR distance).
        forward_half_angle: rays within +-this angle of body forward give d_fwd [rad]; ours.
        heading_min_speed: h = v_xy / max(|v_xy|, heading_min_speed) [m/s], so the heading
            term fades out continuously when the robot stands still; ours.
        min_lidar: rays are clamped to at least this before the log of R_safety [m]; ours.
    """

    checkpoint_period: int = 500  # [steps] Table tab:reward_function_detailed
    goal_bonus: float = 50.0  # Table tab:reward_function_detailed, R_goal = 50 * d_0
    collision_penalty: float = 50.0  # Table tab:reward_function_detailed
    clearance_distance: float = 1.0  # [m] ours
    forward_half_angle: float = math.pi / 6  # [rad] ours (+-30 deg)
    heading_min_speed: float = 0.1  # [m/s] ours
    min_lidar: float = 0.05  # [m] ours


def r_distance(dist_prev: Tensor, dist: Tensor, dt: float, v_max: float) -> Tensor:
    """R_distance = (d_{t-1} - d_t) / (dt * v_max): goal progress normalised by max speed.

    Args: dist_prev, dist: (E,) goal distance before / after the step [m]; dt [s]; v_max
    [m/s] the robot's maximum linear speed. Returns (E,), in [-1, 1] for feasible motion.
    """
    return (dist_prev - dist) / (dt * v_max)


def r_checkpoint(
    dist: Tensor, checkpoint_dist: Tensor, episode_step: Tensor, period: int = 500
) -> tuple[Tensor, Tensor]:
    """R_checkpoint = Δd_check = d_check - d_t, paid when episode_step % period == 0.

    Args:
        dist: (E,) goal distance after the step [m].
        checkpoint_dist: (E,) goal distance at the last checkpoint (d_0 at episode start).
        episode_step: (E,) long, steps taken in the episode including this one.
        period: checkpoint period in steps (500, Table tab:reward_function_detailed).

    Returns:
        (reward (E,), updated checkpoint_dist (E,)) — d_check := d_t where paid.
    """
    due = (episode_step > 0) & (episode_step % period == 0)
    reward = torch.where(due, checkpoint_dist - dist, torch.zeros_like(dist))
    return reward, torch.where(due, dist, checkpoint_dist)


def forward_clearance_weight(
    scan: Tensor, clearance_distance: float = 1.0, half_angle: float = math.pi / 6
) -> Tensor:
    """w_clearance = clip(d_fwd / clearance_distance, 0, 1), d_fwd = min of forward rays.

    Args: scan: (E, R) ray distances, ray i at body angle 2*pi*i/R (ray 0 ahead).
    Returns (E,) in [0, 1]: 1 when the way ahead is free for `clearance_distance` metres.
    """
    num_rays = scan.shape[-1]
    angles = torch.arange(num_rays, device=scan.device) * (2 * math.pi / num_rays)
    wrapped = torch.remainder(angles + math.pi, 2 * math.pi) - math.pi  # in [-pi, pi)
    forward = wrapped.abs() <= half_angle + 1e-6
    d_fwd = scan[:, forward].min(dim=-1).values
    return (d_fwd / clearance_distance).clamp(0.0, 1.0)


def r_heading(
    velocity_xy: Tensor, goal_dir_xy: Tensor, w_clearance: Tensor, min_speed: float = 0.1
) -> Tensor:
    """R_heading = (h · g) · w_clearance, h the achieved-motion heading, g the goal direction.

    h = v_xy / max(|v_xy|, min_speed) (unit vector when moving, fading to 0 at rest), so the
    term rewards *achieved velocity* aligned with the goal (paper §3.4.1).

    Args: velocity_xy: (E, 2) achieved body velocity [m/s]; goal_dir_xy: (E, 2) unit goal
    direction in the same (body) frame; w_clearance: (E,) in [0, 1]. Returns (E,) in [-1, 1].
    """
    speed = velocity_xy.norm(dim=-1, keepdim=True).clamp_min(min_speed)
    heading = velocity_xy / speed
    return (heading * goal_dir_xy).sum(dim=-1) * w_clearance


def r_goal(reached: Tensor, initial_dist: Tensor, bonus: float = 50.0) -> Tensor:
    """R_goal = 50 * d_0 on success (sparse), 0 otherwise.

    Args: reached: (E,) bool; initial_dist: (E,) d_0 [m]. Returns (E,).
    """
    return reached.to(initial_dist.dtype) * bonus * initial_dist


def p_linear_smooth(velocity_xy: Tensor, prev_velocity_xy: Tensor) -> Tensor:
    """P_linear_smooth = ||v_xy,t - v_xy,t-1||^2 of the achieved velocity. (E,2),(E,2) -> (E,)."""
    return (velocity_xy - prev_velocity_xy).square().sum(dim=-1)


def p_yaw_smooth(yaw_rate: Tensor, prev_yaw_rate: Tensor) -> Tensor:
    """P_yaw_smooth = (v_yaw,t - v_yaw,t-1)^2 of the achieved yaw rate. (E,),(E,) -> (E,)."""
    return (yaw_rate - prev_yaw_rate).square()


def p_stability(tilt: Tensor, roll_threshold: float, pitch_threshold: float) -> Tensor:
    """P_stability = max(|phi| - phi_th, 0)^2 + max(|theta| - theta_th, 0)^2.

    Args: tilt: (E, 2) body roll phi and pitch theta [rad]; thresholds [rad] from the plant's
    controller profile. Returns (E,).
    """
    roll_excess = (tilt[:, 0].abs() - roll_threshold).clamp_min(0.0)
    pitch_excess = (tilt[:, 1].abs() - pitch_threshold).clamp_min(0.0)
    return roll_excess.square() + pitch_excess.square()


def r_safety(scan: Tensor, min_lidar: float = 0.05) -> Tensor:
    """R_safety = E_i[log d_lidar,i], rays clamped to >= min_lidar. (E, R) -> (E,)."""
    return scan.clamp_min(min_lidar).log().mean(dim=-1)


def p_collision(collided: Tensor, penalty: float = 50.0) -> Tensor:
    """P_collision = 50 on collision (sparse), 0 otherwise. (E,) bool -> (E,)."""
    return collided.to(torch.float32) * penalty


@dataclass(frozen=True)
class RewardInputs:
    """Everything one env step gives the reward (all (num_envs, ...), achieved motion).

    Attributes:
        dist_prev, dist: (E,) goal distance before / after the step [m].
        initial_dist: (E,) d_0 of the episode [m].
        checkpoint_dist: (E,) goal distance at the last checkpoint [m].
        episode_step: (E,) long, steps in the episode including this one.
        velocity, prev_velocity: (E, 3) achieved body velocity now / one step earlier.
        goal_dir: (E, 2) unit goal direction, body frame.
        scan: (E, R) LiDAR after the step [m].
        tilt: (E, 2) roll, pitch [rad].
        collided, reached: (E,) bool.
    """

    dist_prev: Tensor
    dist: Tensor
    initial_dist: Tensor
    checkpoint_dist: Tensor
    episode_step: Tensor
    velocity: Tensor
    prev_velocity: Tensor
    goal_dir: Tensor
    scan: Tensor
    tilt: Tensor
    collided: Tensor
    reached: Tensor


# (inputs) -> (weighted terms by name, total (E,), updated checkpoint distance (E,))
RewardFn = Callable[[RewardInputs], tuple[dict[str, Tensor], Tensor, Tensor]]


def compute_rewards(
    inputs: RewardInputs,
    *,
    dt: float,
    v_max: float,
    roll_threshold: float,
    pitch_threshold: float,
    weights: RewardWeights = RewardWeights(),
    params: RewardParams = RewardParams(),
) -> tuple[dict[str, Tensor], Tensor, Tensor]:
    """All terms of Table tab:reward_function_detailed for one batched step.

    Returns:
        terms: name -> (E,) WEIGHTED contribution weight_k * term_k (they sum to `total`).
        total: (E,) reward.
        checkpoint_dist: (E,) updated d_check (see `r_checkpoint`).
    """
    checkpoint, checkpoint_dist = r_checkpoint(
        inputs.dist, inputs.checkpoint_dist, inputs.episode_step, params.checkpoint_period
    )
    w_clear = forward_clearance_weight(inputs.scan, params.clearance_distance, params.forward_half_angle)
    raw = {
        "distance": r_distance(inputs.dist_prev, inputs.dist, dt, v_max),
        "checkpoint": checkpoint,
        "heading": r_heading(inputs.velocity[:, :2], inputs.goal_dir, w_clear, params.heading_min_speed),
        "goal": r_goal(inputs.reached, inputs.initial_dist, params.goal_bonus),
        "linear_smooth": p_linear_smooth(inputs.velocity[:, :2], inputs.prev_velocity[:, :2]),
        "yaw_smooth": p_yaw_smooth(inputs.velocity[:, 2], inputs.prev_velocity[:, 2]),
        "stability": p_stability(inputs.tilt, roll_threshold, pitch_threshold),
        "safety": r_safety(inputs.scan, params.min_lidar),
        "collision": p_collision(inputs.collided, params.collision_penalty),
    }
    w = weights.as_dict()
    terms = {name: w[name] * value for name, value in raw.items()}
    total = torch.stack(list(terms.values())).sum(dim=0)
    return terms, total, checkpoint_dist
