"""NavEnv: the batched stage-2 training environment (paper §4.1 "Simulation Environment").

E envs share one robot plant batch and live in a pool of W obstacle forests (l = 40 m,
N_o = 500); a fraction of the pool is regenerated on the runner's schedule. Each env starts
at a random collision-free pose with a distant goal and auto-resets on collision, success
or time-out. Observation = scan (E, 144) + 7-D state (E, 7); rewards from the ACHIEVED
motion (Table tab:reward_function_detailed, or a baseline's reward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import Tensor

from cenav.embodiments.plant import Plant
from cenav.errors import ConfigError
from cenav.rl.rewards import RewardFn, RewardInputs, RewardParams, RewardWeights, compute_rewards
from cenav.sim.nav_sim import NavSim, SimParams
from cenav.world.forest import forest_side, obstacle_forest
from cenav.world.world import World, concat_worlds

__all__ = ["EnvParams", "EnvStep", "NavEnv", "RewardFn", "cenav_reward_fn"]

@dataclass(frozen=True)
class EnvParams:
    """Training environment settings.

    Attributes:
        world_size: side of the training square [m] (paper §4.1: l = 40 m; docs/DESIGN.md §3
            "World" reads l as the half-extent, so 80 m).
        num_obstacles: N_o (paper §4.1 training: 500).
        num_worlds: size W of the world pool (ours).
        replace_fraction: share of the pool replaced by `refresh_worlds` (ours).
        goal_min_distance: start-goal straight-line distance at least this [m] (ours:
            "distant goals", paper §4.1).
        max_episode_steps: time-out [steps] (ours: 100 s at dt = 0.1 s).
        pairs_per_world: start-goal pairs pre-sampled per world when it enters the pool;
            resets draw from this bank (one connectivity raster per world, not per reset).
        sim: simulator settings (dt 0.1 s, 144 rays, 4 m).
    """

    world_size: float = forest_side(40.0)  # [m] paper §4.1 l = 40 m, read as the half-extent (80 m)
    num_obstacles: int = 500  # paper §4.1
    num_worlds: int = 16  # ours
    replace_fraction: float = 0.25  # ours
    goal_min_distance: float = 10.0  # [m] ours
    max_episode_steps: int = 1000  # [steps] ours
    pairs_per_world: int = 256  # ours
    sim: SimParams = field(default_factory=SimParams)

    def __post_init__(self) -> None:
        if self.num_worlds < 1 or self.max_episode_steps < 1 or self.world_size <= 0 or self.pairs_per_world < 1:
            raise ConfigError(f"invalid EnvParams: {self}")
        if not 0.0 <= self.replace_fraction <= 1.0:
            raise ConfigError(f"replace_fraction must lie in [0, 1], got {self.replace_fraction}")


@dataclass(frozen=True)
class EnvStep:
    """What one `NavEnv.step` returns (all (E, ...)).

    scan, state: observation for the NEXT action (a reset env's first observation);
    reward (E,); terms: name -> (E,) weighted reward terms; done (E,) bool (any end);
    timeout (E,) bool (ended by the time limit only); reached, collided (E,) bool;
    episode_return (E,), episode_length (E,) long: values of the episodes that just ended.
    """

    scan: Tensor
    state: Tensor
    reward: Tensor
    terms: dict[str, Tensor]
    done: Tensor
    timeout: Tensor
    reached: Tensor
    collided: Tensor
    episode_return: Tensor
    episode_length: Tensor


def cenav_reward_fn(
    plant: Plant, dt: float, weights: RewardWeights = RewardWeights(), params: RewardParams = RewardParams()
) -> RewardFn:
    """The CE-Nav reward (Table tab:reward_function_detailed) for `plant`: v_max = its vx
    limit; tilt thresholds from its controller profile (ideal plant: never penalised)."""
    controller = getattr(getattr(plant, "profile", None), "controller", None)
    roll_th = getattr(controller, "roll_threshold", math.inf)
    pitch_th = getattr(controller, "pitch_threshold", math.inf)
    v_max = float(plant.limits.vx)

    def fn(inputs: RewardInputs) -> tuple[dict[str, Tensor], Tensor, Tensor]:
        return compute_rewards(inputs, dt=dt, v_max=v_max, roll_threshold=roll_th,
                               pitch_threshold=pitch_th, weights=weights, params=params)

    return fn


class NavEnv:
    """Batched auto-resetting navigation env over a world pool and one plant batch.

    Attributes:
        num_envs: E.
        sim: the NavSim (pose (E, 3), goal (E, 2), world_idx (E,) ...).
        episode_step: (E,) long, steps taken in the current episode.
        initial_dist: (E,) d_0 of the current episode [m].
        checkpoint_dist: (E,) goal distance at the last checkpoint [m].
        prev_velocity: (E, 3) achieved velocity of the previous step.
        episode_return: (E,) running sum of rewards of the current episode.
    """

    def __init__(self, plant: Plant, params: EnvParams = EnvParams(), reward_fn: RewardFn | None = None,
                 seed: int = 0, device: torch.device | str = "cpu", world: World | None = None) -> None:
        self.params, self.device = params, torch.device(device)
        self.num_envs = int(plant.num_envs)
        self.generator = torch.Generator(device="cpu").manual_seed(seed)
        self._world_seed = seed * 100_003
        if world is None:
            world = self._new_worlds(params.num_worlds)
        self.sim = NavSim(world.to(self.device), plant, params.sim)
        self._bank_start, self._bank_goal = self._sample_bank(self.sim.world)
        self.reward_fn = reward_fn or cenav_reward_fn(plant, params.sim.dt)
        E, dev = self.num_envs, self.device
        self.episode_step = torch.zeros(E, dtype=torch.long, device=dev)
        self.initial_dist = torch.zeros(E, device=dev)
        self.checkpoint_dist = torch.zeros(E, device=dev)
        self.prev_velocity = torch.zeros(E, 3, device=dev)
        self.episode_return = torch.zeros(E, device=dev)
        self._reset_envs(torch.ones(E, dtype=torch.bool, device=dev))

    @property
    def world(self) -> World:
        """The current world pool."""
        return self.sim.world

    def _new_worlds(self, n: int) -> World:
        self._world_seed += 1
        return obstacle_forest(n, self.params.world_size, self.params.num_obstacles, seed=self._world_seed)

    def _sample_bank(self, world: World) -> tuple[Tensor, Tensor]:
        """(W, P, 2) starts and goals: collision-free for the robot, a path between them,
        >= goal_min_distance apart (`sample_start_goal`, P = pairs_per_world)."""
        from cenav.world.sampling import sample_start_goal

        W, P = world.num_worlds, self.params.pairs_per_world
        idx = torch.arange(W).repeat_interleave(P)
        start, goal = sample_start_goal(world, idx, self.sim.plant.radius,
                                        self.params.goal_min_distance, self.generator)
        return start.reshape(W, P, 2).to(self.device), goal.reshape(W, P, 2).to(self.device)

    def _reset_envs(self, mask: Tensor) -> None:
        """New episodes where mask (E,) bool: a random world of the pool, a random pair of
        its bank (start, distant goal), uniform yaw."""
        n = int(mask.sum())
        if n == 0:
            return
        W, P = self.world.num_worlds, self.params.pairs_per_world
        world_idx = torch.randint(0, W, (n,), generator=self.generator).to(self.device)
        pair = torch.randint(0, P, (n,), generator=self.generator).to(self.device)
        start, goal = self._bank_start[world_idx, pair], self._bank_goal[world_idx, pair]
        yaw = (torch.rand(n, generator=self.generator) * 2 * math.pi - math.pi).to(self.device)
        self.sim.reset(start.to(self.device), yaw, goal.to(self.device), world_idx, mask=mask)
        d0 = torch.linalg.vector_norm(goal.to(self.device) - start.to(self.device), dim=1)
        self.initial_dist[mask] = d0
        self.checkpoint_dist[mask] = d0
        self.episode_step[mask] = 0
        self.prev_velocity[mask] = 0.0
        self.episode_return[mask] = 0.0

    def observe(self) -> tuple[Tensor, Tensor]:
        """(scan (E, 144) [m], state (E, 7)) of the current step."""
        obs = self.sim.observe()
        return obs.scan, obs.state

    def refresh_worlds(self) -> int:
        """Replace round(replace_fraction * W) worlds of the pool with new forests and reset
        the envs that lived in them. Returns how many worlds were replaced."""
        W = self.world.num_worlds
        k = min(W, round(self.params.replace_fraction * W))
        if k == 0:
            return 0
        old = torch.randperm(W, generator=self.generator)[:k].to(self.device)
        keep = torch.ones(W, dtype=torch.bool, device=self.device)
        keep[old] = False
        kept_idx = torch.nonzero(keep).squeeze(1)
        new_pool = self._new_worlds(k).to(self.device)
        parts = [self.world.subset(kept_idx), new_pool] if len(kept_idx) else [new_pool]
        pool = concat_worlds(parts, self.world.cell_size, self.world.k)
        # remap surviving envs' world indices into the new pool; the rest are reset
        remap = torch.full((W,), -1, dtype=torch.long, device=self.device)
        remap[kept_idx] = torch.arange(len(kept_idx), device=self.device)
        new_idx = remap[self.sim.world_idx]
        affected = new_idx < 0
        self.sim.world = pool
        new_start, new_goal = self._sample_bank(new_pool)
        self._bank_start = torch.cat([self._bank_start[kept_idx], new_start])
        self._bank_goal = torch.cat([self._bank_goal[kept_idx], new_goal])
        self.sim.world_idx = torch.where(affected, torch.zeros_like(new_idx), new_idx)
        self._reset_envs(affected)
        return k

    def step(self, command: Tensor) -> EnvStep:
        """Apply commands (E, 3) [m/s, m/s, rad/s], compute rewards, auto-reset ended envs."""
        res = self.sim.step(command)
        self.episode_step += 1
        reached = res.reached & ~res.collided
        inputs = RewardInputs(
            dist_prev=res.dist_prev, dist=res.dist, initial_dist=self.initial_dist,
            checkpoint_dist=self.checkpoint_dist, episode_step=self.episode_step,
            velocity=res.velocity, prev_velocity=self.prev_velocity, goal_dir=res.obs.state[:, :2],
            scan=res.obs.scan, tilt=res.tilt, collided=res.collided, reached=reached,
        )
        terms, reward, self.checkpoint_dist = self.reward_fn(inputs)
        self.prev_velocity = res.velocity
        self.episode_return += reward
        terminal = res.collided | reached
        timeout = (self.episode_step >= self.params.max_episode_steps) & ~terminal
        done = terminal | timeout
        ep_return, ep_length = self.episode_return.clone(), self.episode_step.clone()
        if bool(done.any()):
            self._reset_envs(done)
        scan, state = self.observe()
        return EnvStep(scan=scan, state=state, reward=reward, terms=terms, done=done, timeout=timeout,
                       reached=reached, collided=res.collided, episode_return=ep_return,
                       episode_length=ep_length)
