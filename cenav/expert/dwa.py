"""Batched Dynamic Window Approach for a holonomic circular agent (paper §3.3.1, Table tab:dwa_params).

The robot commands body velocity (vx, vy, vyaw). At every control step the planner samples a
grid of candidate velocities inside the dynamic window around the current velocity, rolls
each out at constant velocity for `predict_time`, discards those whose trajectory comes
within `robot_radius` of an obstacle, and scores the rest with the classical DWA objective
(Fox et al. 1997; PythonRobotics' `dwa`): heading to the goal, forward speed, clearance.
Everything is batched over (num_envs, candidates, time); no Python loop touches an env or a
candidate.

References: D. Fox, W. Burgard, S. Thrun, "The Dynamic Window Approach to Collision
Avoidance", IEEE RAM 1997.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from cenav.embodiments.plant import VelocityLimits
from cenav.errors import ConfigError
from cenav.sim.observation import Observation

__all__ = ["EXECUTE", "DWAParams", "DWAPlan", "DWAPlanner", "DWAPolicy", "dynamic_window", "executed_command", "rollout"]


@dataclass(frozen=True)
class DWAParams:
    """Parameters of the DWA expert; defaults are Table tab:dwa_params ("general dynamic
    constraints" of the embodiment-agnostic circular agent).

    The same linear limits apply to vx and vy (holonomic agent). Accelerations bound the
    change of a velocity component's magnitude: speeding up at most `max_accel`, slowing
    down at most `-min_accel`.
    """

    max_speed: float = 1.5  # [m/s] Table tab:dwa_params max_speed
    min_speed: float = -1.5  # [m/s] Table tab:dwa_params min_speed
    max_yaw_rate: float = 1.57  # [rad/s] Table tab:dwa_params max_yaw_rate
    min_yaw_rate: float = -1.57  # [rad/s] Table tab:dwa_params min_yaw_rate
    max_accel: float = 1.5  # [m/s^2] Table tab:dwa_params max_accel
    min_accel: float = -5.0  # [m/s^2] Table tab:dwa_params min_accel (max deceleration)
    max_delta_yaw_rate: float = 5.23  # [rad/s^2] Table tab:dwa_params max_delta_yaw_rate
    min_delta_yaw_rate: float = -5.23  # [rad/s^2] Table tab:dwa_params min_delta_yaw_rate
    v_resolution: float = 0.1  # [m/s] Table tab:dwa_params v_resolution
    yaw_rate_resolution: float = 0.17  # [rad/s] Table tab:dwa_params yaw_rate_resolution
    dt: float = 0.1  # [s] Table tab:dwa_params dt (rollout step = control step)
    predict_time: float = 1.0  # [s] Table tab:dwa_params predict_time
    robot_radius: float = 0.2  # [m] Table tab:dwa_params robot_radius
    goal_tolerance: float = 0.4  # [m] Table tab:dwa_params goal_tolerance (dataset episodes)
    to_goal_cost_gain: float = 1.0  # [1/rad] Table tab:dwa_params to_goal_cost_gain
    speed_cost_gain: float = 15.0  # [s/m] Table tab:dwa_params speed_cost_gain
    obstacle_cost_gain: float = 0.5  # [m] Table tab:dwa_params obstacle_cost_gain
    delta: float = 0.1  # [-] keep Score >= (1 - delta) * Score_max, paper §3.3.1
    clearance_cap: float = 2.0  # [m] clearance beyond this counts as this (ours; cost floor 0.25)
    # Motion model of the rollouts (ours, docs/DESIGN.md §3 "DWA tuned to a robot"); the
    # defaults give the paper's constant-velocity rollouts of the ideal agent.
    latency: float = 0.0  # [s] the current velocity persists this long before a command acts
    response_time: float = 0.0  # [s] first-order time constant of vx, vy (0: instantaneous)
    yaw_response_time: float = 0.0  # [s] first-order time constant of vyaw (0: instantaneous)

    @property
    def num_steps(self) -> int:
        """T = predict_time / dt rollout steps (10 at the defaults)."""
        return max(1, round(self.predict_time / self.dt))

    @property
    def num_linear_samples(self) -> int:
        """Samples per linear axis: ceil(window width / v_resolution), the window of a moving
        robot being (max_accel - min_accel)·dt = 0.65 m/s -> 7 samples (spacing 0.108 m/s)."""
        width = (self.max_accel - self.min_accel) * self.dt
        return max(2, math.ceil(width / self.v_resolution - 1e-9))

    @property
    def num_yaw_samples(self) -> int:
        """Samples of the yaw rate: ceil((max_delta - min_delta)·dt / yaw_rate_resolution) =
        ceil(1.046 / 0.17) = 7 at the defaults (spacing 0.174 rad/s)."""
        width = (self.max_delta_yaw_rate - self.min_delta_yaw_rate) * self.dt
        return max(2, math.ceil(width / self.yaw_rate_resolution - 1e-9))

    @property
    def num_candidates(self) -> int:
        """C = n_lin · n_lin · n_yaw (7·7·7 = 343 at the defaults)."""
        return self.num_linear_samples**2 * self.num_yaw_samples


@dataclass(frozen=True)
class DWAPlan:
    """Result of one planning step.

    Attributes:
        best: (E, 3) chosen command (vx, vy, vyaw) = argmax Score.
        candidates: (E, C, 3) sampled commands.
        scores: (E, C) Score = 1 / (1 + cost) for admissible candidates, 0 otherwise.
        keep: (E, C) bool, admissible and Score >= (1 - delta) · Score_max (the multi-modal
            expert labels of the stage-1 dataset).
        admissible: (E, C) bool, trajectory clearance > robot_radius at every step.
    """

    best: Tensor
    candidates: Tensor
    scores: Tensor
    keep: Tensor
    admissible: Tensor


def _axis_window(
    v: Tensor, accel: float, decel: float, dt: float, lo_lim: float, hi_lim: float
) -> tuple[Tensor, Tensor]:
    """Reachable interval of one velocity component after `dt`.

    |v| may grow by at most accel·dt and shrink by at most decel·dt; shrinking past zero
    spends the rest of the step accelerating the other way:
        up = |v| + accel·dt,  down = |v| - decel·dt  if |v| >= decel·dt
                              down = -accel·(dt - |v|/decel)  otherwise
    then the interval is clipped to [lo_lim, hi_lim].

    Args:
        v: (E,) current component.
    Returns:
        lo, hi: (E,) bounds with lo <= hi.
    """
    u = v.abs()
    up = u + accel * dt
    down = torch.where(u >= decel * dt, u - decel * dt, -accel * (dt - u / decel))
    pos = v >= 0
    lo = torch.where(pos, down, -up).clamp(lo_lim, hi_lim)
    hi = torch.where(pos, up, -down).clamp(lo_lim, hi_lim)
    return lo, hi


def dynamic_window(
    velocity: Tensor, params: DWAParams, limits: VelocityLimits | None = None
) -> Tensor:
    """Candidate commands: an even grid over the dynamic window around `velocity`.

    Window per axis from `_axis_window` (linear axes: max_accel / -min_accel; yaw:
    max_delta_yaw_rate / -min_delta_yaw_rate), clipped to the kinematic limits
    (Table tab:dwa_params, intersected with the robot's range [limits.lower, limits.upper]
    when given; an axis the robot lacks collapses to 0). Each axis is
    sampled at n evenly spaced values lo + (hi - lo)·k/(n-1), k = 0..n-1, n from
    `DWAParams.num_linear_samples` / `num_yaw_samples`.

    Args:
        velocity: (E, 3) current body velocity (vx, vy, vyaw).
    Returns:
        (E, C, 3) candidates, C = params.num_candidates, ordered vx-major, then vy, vyaw.
    """
    vmax, vmin = params.max_speed, params.min_speed
    wmax, wmin = params.max_yaw_rate, params.min_yaw_rate
    vx_hi, vx_lo, vy_hi, vy_lo = vmax, vmin, vmax, vmin
    if limits is not None:  # the robot's range per axis, [lower_i, upper_i]
        (x_lo, y_lo, w_lo), (x_hi, y_hi, w_hi) = limits.lower, limits.upper
        vx_hi, vx_lo = min(vmax, x_hi), max(vmin, x_lo)
        vy_hi, vy_lo = min(vmax, y_hi), max(vmin, y_lo)
        wmax, wmin = min(wmax, w_hi), max(wmin, w_lo)
    a, d, dt = params.max_accel, -params.min_accel, params.dt
    wa, wd = params.max_delta_yaw_rate, -params.min_delta_yaw_rate
    bounds = (
        _axis_window(velocity[:, 0], a, d, dt, vx_lo, vx_hi),
        _axis_window(velocity[:, 1], a, d, dt, vy_lo, vy_hi),
        _axis_window(velocity[:, 2], wa, wd, dt, wmin, wmax),
    )
    counts = (params.num_linear_samples, params.num_linear_samples, params.num_yaw_samples)
    axes = []
    for (lo, hi), n in zip(bounds, counts, strict=True):  # 3 axes, not envs
        t = torch.linspace(0.0, 1.0, n, device=velocity.device, dtype=velocity.dtype)
        axes.append(lo[:, None] + (hi - lo)[:, None] * t)  # (E, n)
    ax, ay, aw = axes
    E = velocity.shape[0]
    nx, ny, nw = counts
    grid = torch.stack(
        (
            ax[:, :, None, None].expand(E, nx, ny, nw),
            ay[:, None, :, None].expand(E, nx, ny, nw),
            aw[:, None, None, :].expand(E, nx, ny, nw),
        ),
        dim=-1,
    )
    return grid.reshape(E, nx * ny * nw, 3)


def rollout(
    pose: Tensor,
    candidates: Tensor,
    dt: float,
    steps: int,
    velocity: Tensor | None = None,
    response: tuple[float, float, float] = (0.0, 0.0, 0.0),
    latency: float = 0.0,
) -> Tensor:
    """Rollouts of every candidate (forward Euler, as the simulator).

    Constant velocity (the paper's DWA; `response` all 0 and `latency` 0):
        yaw_k = yaw_0 + k·vyaw·dt
        p_{k+1} = p_k + R(yaw_k)·(vx, vy)·dt,  k = 0..T-1
    With a first-order response of time constants tau = `response` (per axis) from the
    current `velocity` v_0, the velocity during step k is
        v_k = c + (v_0 - c)·exp(-(k + 1)·dt / tau)
    (the step-end value of the lag), and yaw_k = yaw_0 + dt·sum_{j<k} vyaw_j. With `latency`
    L the rollout starts from the pose that v_0 reaches after L: (p_0 + R(yaw_0)·v_0·L,
    yaw_0 + vyaw_0·L).

    Args:
        pose: (E, 3) world pose (x, y, yaw).
        candidates: (E, C, 3) body commands c = (vx, vy, vyaw).
        velocity: (E, 3) current body velocity v_0 (needed when `response` or `latency` is
            non-zero).
        response: (tau_vx, tau_vy, tau_vyaw) [s].
        latency: L [s].
    Returns:
        (E, C, T, 3) poses after steps 1..T.
    """
    k = torch.arange(steps, device=pose.device, dtype=pose.dtype)  # (T,)
    lagged = any(t > 0 for t in response)
    if velocity is not None and latency > 0:
        c0, s0 = torch.cos(pose[:, 2]), torch.sin(pose[:, 2])
        shift = torch.stack(
            (
                (c0 * velocity[:, 0] - s0 * velocity[:, 1]) * latency,
                (s0 * velocity[:, 0] + c0 * velocity[:, 1]) * latency,
                velocity[:, 2] * latency,
            ),
            dim=1,
        )
        pose = pose + shift
    if lagged and velocity is not None:
        tau = torch.tensor(response, device=pose.device, dtype=pose.dtype)  # (3,)
        # decay_k = exp(-(k+1) dt / tau), 0 for tau = 0: (T, 3)
        decay = torch.where(
            tau > 0, torch.exp(-(k[:, None] + 1) * dt / tau.clamp_min(1e-9)), torch.zeros_like(tau)
        )
        c = candidates[:, :, None, :]  # (E, C, 1, 3)
        vel = c + (velocity[:, None, None, :] - c) * decay  # (E, C, T, 3)
        vx, vy, w = vel[..., 0], vel[..., 1], vel[..., 2]
        turned = torch.cumsum(w, dim=-1) - w  # sum_{j<k} vyaw_j
        yaw_k = pose[:, None, None, 2] + dt * turned
        yaw_end = yaw_k[..., -1:] + w[..., -1:] * dt
        yaw_end = torch.cat((yaw_k[..., 1:], yaw_end), dim=-1)
    else:
        vx, vy, w = candidates[..., 0:1], candidates[..., 1:2], candidates[..., 2:3]  # (E, C, 1)
        yaw_k = pose[:, None, None, 2] + w * dt * k  # (E, C, T) heading during step k
        yaw_end = yaw_k + w * dt
    c, s = torch.cos(yaw_k), torch.sin(yaw_k)
    dx = (c * vx - s * vy) * dt
    dy = (s * vx + c * vy) * dt
    x = pose[:, None, None, 0] + torch.cumsum(dx, dim=-1)
    y = pose[:, None, None, 1] + torch.cumsum(dy, dim=-1)
    return torch.stack((x, y, yaw_end), dim=-1)


def _wrap(angle: Tensor) -> Tensor:
    """Wrap to (-pi, pi]: atan2(sin a, cos a)."""
    return torch.atan2(torch.sin(angle), torch.cos(angle))


class DWAPlanner:
    """Batched DWA over (num_envs, candidates, steps).

    Objective of an admissible candidate (PythonRobotics-style, all terms >= 0):
        heading_cost  = |wrap(atan2(g - p_T) - yaw_T)|          [rad], end of the rollout;
                        min_k ||p_k - g|| [m] when the rollout enters the goal disc
                        (goal_tolerance), whose later points are then ignored (it stops)
        speed_cost    = |v_des - vx|                           [m/s], v_des = min(v_fwd_max,
                        ||g - p_0|| / predict_time): full forward speed (v_fwd_max = the
                        forward limit) until the goal is within one horizon, then slower
        obstacle_cost = 1 / min_k clearance(p_k)                [1/m], clearance capped at 2 m
        cost = to_goal_cost_gain·heading_cost + speed_cost_gain·speed_cost
               + obstacle_cost_gain·obstacle_cost
    A candidate is inadmissible when min_k clearance(p_k) <= robot_radius (the circle would
    touch an obstacle within predict_time).

    Score = 1 / (1 + cost) for admissible candidates and 0 for the rest. The map is positive,
    bounded by 1 and decreasing in cost, and stays defined at cost 0, so the paper's rule
    Score >= (1 - delta)·Score_max is well defined; it reads
        cost <= cost_min + delta/(1 - delta)·(1 + cost_min),
    a band that is relative to the best cost but never narrower than 0.11 cost units.

    Args:
        params: DWA parameters (Table tab:dwa_params).
        limits: robot command range; the window is clipped to it per axis and the target
            forward speed is at most its forward limit (None: only the table's kinematic
            constraints).
    """

    def __init__(self, params: DWAParams = DWAParams(), limits: VelocityLimits | None = None):
        self.params = params
        self.limits = limits
        fwd = params.max_speed if limits is None else min(params.max_speed, limits.forward)
        self._forward_max = fwd

    def plan(self, obs: Observation) -> DWAPlan:
        """One planning step for every env of `obs` (uses pose, goal, velocity, world,
        world_idx). Shapes: E = num_envs, C = params.num_candidates, T = params.num_steps."""
        p = self.params
        cand = dynamic_window(obs.velocity, p, self.limits)  # (E, C, 3)
        response = (p.response_time, p.response_time, p.yaw_response_time)
        traj = rollout(obs.pose, cand, p.dt, p.num_steps, obs.velocity, response, p.latency)  # (E, C, T, 3)
        E, C, T, _ = traj.shape
        # Rollouts end at the goal: a rollout that enters the goal disc (goal_tolerance)
        # stops there, so its later points are neither checked nor scored.
        goal_gap = torch.linalg.vector_norm(traj[..., :2] - obs.goal[:, None, None, :], dim=-1)
        inside = goal_gap <= p.goal_tolerance  # (E, C, T)
        after_goal = (inside.cumsum(dim=-1) - inside.long()) > 0  # strictly after first entry
        reaches = inside.any(dim=-1)  # (E, C)

        pts = traj[..., :2].reshape(E, C * T, 2)
        clear = obs.world.clearance(pts, obs.world_idx, cap=p.clearance_cap).reshape(E, C, T)
        clear = torch.where(after_goal, p.clearance_cap, clear)
        min_clear = clear.amin(dim=-1)  # (E, C)
        admissible = min_clear > p.robot_radius

        end = traj[:, :, -1, :]  # (E, C, 3)
        to_goal = obs.goal[:, None, :] - end[..., :2]
        heading = _wrap(torch.atan2(to_goal[..., 1], to_goal[..., 0]) - end[..., 2]).abs()
        # A rollout that reaches the goal costs its closest approach [m] instead (<= 0.4),
        # which also avoids orbiting a goal inside the full-speed turning circle.
        heading = torch.where(reaches, goal_gap.amin(dim=-1), heading)
        # Target forward speed: full speed, but no faster than reaching the goal within
        # the horizon, v_des = min(v_fwd_max, ||g - p_0|| / predict_time).
        dist = torch.linalg.vector_norm(obs.goal - obs.pose[:, :2], dim=-1)  # (E,)
        v_des = torch.clamp(dist / p.predict_time, max=self._forward_max)
        speed = (v_des[:, None] - cand[..., 0]).abs()
        obstacle = 1.0 / min_clear.clamp_min(1e-6)
        cost = (
            p.to_goal_cost_gain * heading
            + p.speed_cost_gain * speed
            + p.obstacle_cost_gain * obstacle
        )
        score = torch.where(admissible, 1.0 / (1.0 + cost.clamp_min(0.0)), torch.zeros_like(cost))
        score_max = score.amax(dim=-1, keepdim=True)  # (E, 1)
        keep = admissible & (score >= (1.0 - p.delta) * score_max)
        # No admissible candidate: take the one that stays farthest from obstacles.
        any_ok = admissible.any(dim=-1)
        pick = torch.where(any_ok, score.argmax(dim=-1), min_clear.argmax(dim=-1))  # (E,)
        best = cand.gather(1, pick[:, None, None].expand(E, 1, 3)).squeeze(1)
        return DWAPlan(best=best, candidates=cand, scores=score, keep=keep, admissible=admissible)


# Which command of a plan drives the agent: DWA's argmax, or one kept candidate drawn
# uniformly (the policy VelFlow imitates; docs/DESIGN.md §3 "Which command DWA executes").
EXECUTE = ("best", "kept")


def executed_command(plan: DWAPlan, execute: str, gen: torch.Generator) -> Tensor:
    """The command (E, 3) that drives the agent: `plan.best` ("best"), or ("kept") one kept
    candidate per env drawn uniformly, P(c) = keep_c / sum(keep); an env with no kept
    candidate executes `plan.best` (DWA's fallback when nothing is admissible)."""
    if execute == "best":
        return plan.best
    w = plan.keep.float()  # (E, C)
    none = w.sum(1) == 0
    w[none] = 1.0  # any row; replaced by best below
    pick = torch.multinomial(w.cpu(), 1, generator=gen)[:, 0].to(w.device)  # (E,)
    cmd = plan.candidates[torch.arange(w.shape[0], device=w.device), pick]
    return torch.where(none[:, None], plan.best, cmd)


class DWAPolicy:
    """DWA as a `cenav.policy.Policy`: the command is `DWAPlanner.plan(obs).best`, or with
    `execute="kept"` a kept candidate drawn uniformly per step (`executed_command`).

    With `limits` (and accelerations / radius in `params`) taken from a robot profile this is
    the paper's baseline "DWA tuned to the robot" (§4 Main Results).
    """

    def __init__(self, params: DWAParams = DWAParams(), limits: VelocityLimits | None = None,
                 execute: str = "best", seed: int = 0):
        if execute not in EXECUTE:
            raise ConfigError(f"execute must be one of {list(EXECUTE)}, got {execute!r}")
        self.planner = DWAPlanner(params, limits)
        self.execute = execute
        self.gen = torch.Generator().manual_seed(seed)

    def reset(self, mask: Tensor | None = None) -> None:
        """DWA has no per-env memory (it reads the current velocity from the observation)."""

    def act(self, obs: Observation) -> Tensor:
        """Commands (E, 3) (vx [m/s], vy [m/s], vyaw [rad/s])."""
        return executed_command(self.planner.plan(obs), self.execute, self.gen)
