"""Expert data generation: DWA drives the circular agent through procedural worlds (paper §3.3.1).

Each shard is an independent batched rollout (its own seed, worlds and start-goal pairs):
DWA with the general constraints of Table tab:dwa_params plans for every env, the IdealPlant
(0.2 m disc) executes one kept command (or the best one, `execute` below), and every
visited state is stored with EVERY kept candidate (Score >= (1 - delta) Score_max).
Trajectories that collide or time out are dropped as a whole; the bookkeeping is by episode
ids and masks, not per-env loops.

Robot datasets (the Table 2 imitation baselines bc / dp, paper §4 Main Results: "a new
complete dataset ... generated from Go2's successful DWA trajectories"): with `robot` set,
DWA is tuned to that robot (`cenav.expert.dwa_tuning.dwa_params_for`: its radius + margin, its
acceleration limits; its velocity limits) and the agent is driven through the robot's plant
(`make_plant(robot, ...)`), so the stored states carry its tracking imperfections. With
`labels="best"` each state stores the single executed command `DWAPlan.best` (plain
behaviour cloning) instead of the kept set.

Which command is executed (`execute`, docs/DESIGN.md §3 "Which command DWA executes"): the paper
keeps every near-best candidate as a label but does not say which one drives the agent.
"best" executes `DWAPlan.best` (the classical planner); "kept" executes one kept candidate
drawn uniformly per step, so the data's states are those of the policy VelFlow learns (a
sampler of the kept set), not those of the argmax planner.

Relabelled states (`driver`, docs/DESIGN.md §3 "Relabelled states"): a trained expert drives
and DWA only labels, DAgger's data step (Ross et al. 2011). DWA executing its own kept set
veers early and almost never reaches a state where it must brake and pick a side; an expert
that veers late does, and those states then carry DWA's labels.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from cenav.embodiments.controller import make_plant
from cenav.embodiments.ideal import IdealPlant
from cenav.embodiments.plant import Plant
from cenav.embodiments.profiles import resolve_profile, robot_label
from cenav.errors import ConfigError
from cenav.expert.dataset import DatasetWriter, ShardedDataset
from cenav.expert.dwa import EXECUTE, DWAParams, DWAPlanner, executed_command
from cenav.expert.dwa_tuning import dwa_params_for
from cenav.reporting import Cancelled, NullReporter, Reporter
from cenav.sim.nav_sim import NavSim, SimParams
from cenav.sim.observation import Observation
from cenav.world.corridor import corridor_world
from cenav.world.forest import forest_side, obstacle_forest
from cenav.world.sampling import sample_start_goal
from cenav.world.world import World, concat_worlds

__all__ = [
    "EXECUTE",
    "LABELS",
    "PRESETS",
    "DatasetPreset",
    "Driver",
    "GenerationStats",
    "ShardRollout",
    "default_execute",
    "generate_dataset",
    "get_preset",
    "robot_dwa_params",
    "rollout_shard",
]

# driver(obs) -> (E, 3) body-velocity commands [m/s, m/s, rad/s] on obs's device that move the agent
Driver = Callable[[Observation], Tensor]

# What a stored state is labelled with: every kept DWA candidate (VelFlow, the multi-modal
# target, paper §3.3.1) or only the executed best command (behaviour cloning baselines).
LABELS = ("kept", "best")

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DatasetPreset:
    """How much expert data to generate, and in which worlds.

    Attributes:
        name: preset name.
        num_pairs: target state-action pairs over all shards (paper §3.3.1: 10 M).
        pairs_per_shard: a shard's rollout stops starting episodes once this many pairs are
            committed or in flight, then lets the running ones finish (no bias against
            long episodes); shards are added until `num_pairs` is reached.
        heldout_shards: trailing shards kept out of training (validation NLL / MSE).
        num_envs: parallel agents per shard rollout.
        forest_levels: obstacle counts N_o of the forests of a shard (one world per level
            and repeat), in `forest_size` x `forest_size` squares.
        forest_size: forest side [m].
        forest_repeats: forest worlds per level per shard.
        corridors: corridor worlds per shard.
        min_goal_distance: start-goal distance lower bound [m] ("distant random goals").
        max_episode_steps: timeout of one episode [steps of 0.1 s].
        max_shard_steps: hard cap on a shard's rollout [steps].
    """

    name: str
    num_pairs: int
    pairs_per_shard: int
    heldout_shards: int = 1
    num_envs: int = 128
    forest_levels: tuple[int, ...] = (100, 300, 500, 700)  # the benchmark's levels (paper §4)
    forest_size: float = forest_side(20.0)  # [m] the benchmark's square (docs/DESIGN.md §3 "World")
    forest_repeats: int = 2
    corridors: int = 2
    min_goal_distance: float = 6.0  # [m]
    max_episode_steps: int = 200  # 20 s at 0.1 s (>= 6 m at 1.5 m/s with detours)
    max_shard_steps: int = 4000

    @property
    def min_shards(self) -> int:
        """At least one training shard besides the held-out ones."""
        return self.heldout_shards + 1


PRESETS: dict[str, DatasetPreset] = {
    "tiny": DatasetPreset(
        "tiny", num_pairs=1_000, pairs_per_shard=500, num_envs=2, forest_levels=(8,),
        forest_size=6.0, forest_repeats=2, corridors=0, min_goal_distance=2.0,
        max_episode_steps=60, max_shard_steps=120,
    ),
    "quick": DatasetPreset("quick", num_pairs=200_000, pairs_per_shard=40_000, num_envs=128),
    "paper": DatasetPreset(
        "paper", num_pairs=10_000_000, pairs_per_shard=500_000, num_envs=1024,
        forest_repeats=8, corridors=8,
    ),
}


def get_preset(name: str) -> DatasetPreset:
    """The named preset; ConfigError for an unknown name."""
    if name not in PRESETS:
        raise ConfigError(f"unknown dataset preset {name!r}; choose one of {sorted(PRESETS)}")
    return PRESETS[name]


@dataclass(frozen=True)
class ShardRollout:
    """The successful-trajectory data of one shard (numpy, ready for `DatasetWriter`).

    Attributes:
        scan (N, 144) float16; state (N, 7) float32; action (M, 3) float32;
        action_state (M,) int32; episodes / successes: episodes finished / reached.
        steps: rollout steps; env_steps: steps x envs.
    """

    scan: np.ndarray
    state: np.ndarray
    action: np.ndarray
    action_state: np.ndarray
    episodes: int
    successes: int
    steps: int
    env_steps: int


@dataclass
class GenerationStats:
    """Totals of one `generate_dataset` call (new shards only)."""

    shards_written: int = 0
    shards_reused: int = 0
    pairs: int = 0
    states: int = 0
    episodes: int = 0
    successes: int = 0
    env_steps: int = 0
    seconds: float = 0.0
    shard_seconds: list[float] = field(default_factory=list)

    @property
    def pairs_per_second(self) -> float:
        """New pairs per wall-clock second."""
        return self.pairs / self.seconds if self.seconds > 0 else 0.0


def shard_seed(base_seed: int, shard: int) -> int:
    """Seed of shard `shard`: independent of how many shards ran before (resumable)."""
    return int(np.random.SeedSequence([base_seed, shard]).generate_state(1)[0])


def shard_worlds(preset: DatasetPreset, seed: int) -> World:
    """The worlds of one shard: forests at every level of `forest_levels` plus corridors."""
    parts = [
        obstacle_forest(preset.forest_repeats, preset.forest_size, n_o, seed=seed + 7919 * i)
        for i, n_o in enumerate(preset.forest_levels)  # over levels, not envs
    ]
    if preset.corridors > 0:
        parts.append(corridor_world(preset.corridors, seed=seed))
    return concat_worlds(parts)


def _new_episodes(
    world: World, world_idx: Tensor, radius: float, preset: DatasetPreset, gen: torch.Generator
) -> tuple[Tensor, Tensor, Tensor]:
    """Start (M, 2), yaw (M,) uniform in [-pi, pi), goal (M, 2) for envs in `world_idx`."""
    start, goal = sample_start_goal(world, world_idx, radius, preset.min_goal_distance, gen)
    yaw = (torch.rand(len(world_idx), generator=gen) * 2 - 1) * math.pi
    return start, yaw, goal


def robot_dwa_params(robot: str) -> DWAParams:
    """DWA for a dataset of `robot`: Table tab:dwa_params for "ideal", else DWA tuned to the
    robot as the evaluation's DWA baseline is (`cenav.expert.dwa_tuning.dwa_params_for`).
    ConfigError for an unknown robot."""
    return dwa_params_for(resolve_profile(robot))


def _plant(robot: str, num_envs: int, dwa: DWAParams, seed: int, device: torch.device | str) -> Plant:
    """The ideal 0.2 m disc (radius from `dwa`) or `robot`'s controller plant (its limits)."""
    if robot == "ideal":
        return IdealPlant(num_envs, radius=dwa.robot_radius, device=device)
    return make_plant(robot, num_envs, device=device, seed=seed)


def rollout_shard(
    preset: DatasetPreset,
    dwa: DWAParams,
    seed: int,
    device: torch.device | str = "cpu",
    robot: str = "ideal",
    labels: str = "kept",
    execute: str | None = None,
    driver: Driver | None = None,
) -> ShardRollout:
    """Generate one shard: batched DWA episodes (envs batched, loop over time steps); new
    episodes start until `pairs_per_shard` pairs are committed or in flight, then the running
    ones finish (or time out). Only successful episodes are kept.

    `robot` != "ideal" drives the agent through that robot's plant (DWA plans with the
    plant's velocity limits); `labels` is "kept" (every kept candidate per state) or "best"
    (the executed command only, one action per state); `execute` is "best" or "kept" (see
    `executed_command`; None: `default_execute(labels)`).

    With `driver` (DAgger's relabelling, docs/DESIGN.md §3 "Relabelled states"), the driver's
    command moves the agent and DWA only labels: every visited state keeps its kept set,
    and the states of failed episodes are kept too (they are the ones a learner needs);
    `execute` is then ignored. Needs labels "kept". Torch's global RNG, which the driver's
    sampling draws from, is seeded with `seed` for the shard and restored afterwards."""
    execute = default_execute(labels) if execute is None else execute
    _check_choices(labels, execute)
    if driver is None:
        return _rollout(preset, dwa, seed, device, robot, labels, execute, None)
    if labels != "kept":
        raise ConfigError("a driver's states are labelled with DWA's kept set: labels must be 'kept'")
    # the driver samples from torch's global RNG: seeded by the shard's seed, so that a shard
    # is the same whether generated in one run or after a resume
    with torch.random.fork_rng(devices=[] if torch.device(device).type == "cpu" else None):
        torch.manual_seed(seed)
        return _rollout(preset, dwa, seed, device, robot, labels, execute, driver)


def _rollout(
    preset: DatasetPreset, dwa: DWAParams, seed: int, device: torch.device | str, robot: str, labels: str,
    execute: str, driver: Driver | None,
) -> ShardRollout:
    """The body of `rollout_shard` (arguments checked)."""
    gen = torch.Generator().manual_seed(seed)
    world = shard_worlds(preset, seed).to(device)
    E = preset.num_envs
    plant = _plant(robot, E, dwa, seed, device)
    sim = NavSim(world, plant, SimParams(dt=dwa.dt, goal_tolerance=dwa.goal_tolerance))
    planner = DWAPlanner(dwa, plant.limits)
    world_idx = torch.arange(E, device=device) % world.num_worlds
    start, yaw, goal = _new_episodes(world, world_idx, dwa.robot_radius, preset, gen)
    obs = sim.reset(start.to(device), yaw.to(device), goal.to(device), world_idx)

    episode = torch.arange(E, device=device)  # episode id of each env
    next_id = E
    active = torch.ones(E, dtype=torch.bool, device=device)  # still recording
    ep_steps = torch.zeros(E, dtype=torch.long, device=device)
    ep_pairs = torch.zeros(E, dtype=torch.long, device=device)
    scans, states, state_ep, actions, action_rows, succeeded = [], [], [], [], [], []
    committed, rows, episodes, successes, steps = 0, 0, 0, 0, 0
    target = preset.pairs_per_shard
    while steps < preset.max_shard_steps and bool(active.any()):  # over time; envs batched
        steps += 1
        plan = planner.plan(obs)
        command = executed_command(plan, execute, gen) if driver is None else driver(obs)
        if labels == "best":  # one label per recorded state: the executed command
            keep = active[:, None]  # (E, 1)
            env_i = active.nonzero(as_tuple=True)[0]
            actions.append(command[env_i])
        else:
            keep = plan.keep & active[:, None]  # (E, C)
            env_i, cand_i = keep.nonzero(as_tuple=True)
            actions.append(plan.candidates[env_i, cand_i])
        action_rows.append(rows + env_i)
        scans.append(obs.scan.half())
        states.append(obs.state)
        state_ep.append(torch.where(active, episode, -1))
        rows += E
        ep_pairs += keep.sum(1)

        res = sim.step(command)
        ep_steps += 1
        done = active & (res.collided | res.reached | (ep_steps >= preset.max_episode_steps))
        won = done & res.reached & ~res.collided
        stored = done if driver is not None else won  # episodes whose states are kept
        succeeded.append(episode[stored])
        committed += int(ep_pairs[stored].sum())
        episodes += int(done.sum())
        successes += int(won.sum())
        # stop opening episodes once the target is committed or in flight (drain phase)
        in_flight = int(ep_pairs[active & ~done].sum())
        restart = done & (committed + in_flight < target)
        active = active & ~(done & ~restart)
        if bool(restart.any()):
            m = int(restart.sum())
            s, y, g = _new_episodes(world, world_idx[restart], dwa.robot_radius, preset, gen)
            sim.reset(s.to(device), y.to(device), g.to(device), world_idx[restart], mask=restart)
            episode[restart] = torch.arange(next_id, next_id + m, device=device)
            next_id += m
            ep_steps[restart] = 0
            ep_pairs[restart] = 0
        obs = sim.observe()
    return _compact(scans, states, state_ep, actions, action_rows, succeeded, episodes, successes, steps, E)


def _compact(
    scans: list[Tensor], states: list[Tensor], state_ep: list[Tensor], actions: list[Tensor],
    action_rows: list[Tensor], succeeded: list[Tensor], episodes: int, successes: int,
    steps: int, num_envs: int,
) -> ShardRollout:
    """Keep the states of the stored episodes (`succeeded`: the successful ones, or with a
    driver every finished one) that carry >= 1 action; renumber the rows."""
    ep = torch.cat(state_ep)  # (T*E,)
    rows = torch.cat(action_rows)
    has_action = torch.bincount(rows, minlength=len(ep)) > 0
    good = torch.isin(ep, torch.cat(succeeded)) & (ep >= 0) & has_action
    new_row = torch.cumsum(good, 0) - 1  # old row -> new row
    act_ok = good[rows]
    return ShardRollout(
        scan=torch.cat(scans)[good].cpu().numpy(),
        state=torch.cat(states)[good].float().cpu().numpy(),
        action=torch.cat(actions)[act_ok].float().cpu().numpy(),
        action_state=new_row[rows[act_ok]].int().cpu().numpy(),
        episodes=episodes,
        successes=successes,
        steps=steps,
        env_steps=steps * num_envs,
    )


def default_execute(labels: str) -> str:
    """The executed command when none is named: a kept candidate for a multi-modal dataset
    (labels "kept", the General Expert's data: docs/DESIGN.md §3 "Which command DWA
    executes"), DWA's argmax for a baseline's dataset (labels "best": BC / DP imitate what
    DWA executes, paper §4)."""
    return "kept" if labels == "kept" else "best"


def _check_choices(labels: str, execute: str) -> None:
    """ConfigError naming a bad `labels` or `execute`."""
    if labels not in LABELS:
        raise ConfigError(f"labels must be one of {list(LABELS)}, got {labels!r}")
    if execute not in EXECUTE:
        raise ConfigError(f"execute must be one of {list(EXECUTE)}, got {execute!r}")


def generation_params(
    preset: DatasetPreset, dwa: DWAParams, seed: int, robot: str = "ideal", labels: str = "kept",
    execute: str = "best",
) -> dict[str, object]:
    """What the manifest records (and compares to decide on reuse). `robot`, `labels` and
    `execute` are recorded only when not the defaults, so older datasets keep their manifests."""
    params: dict[str, object] = {"preset": asdict(preset), "dwa": asdict(dwa), "seed": seed, "sim_dt": dwa.dt}
    if robot != "ideal":
        params["robot"] = robot
    if labels != "kept":
        params["labels"] = labels
    if execute != "best":
        params["execute"] = execute
    return params


def _keep_stored_target(out_dir: Path, params: dict[str, object]) -> dict[str, object]:
    """`params` with the stored dataset's `preset.num_pairs` when that is the only
    difference: the target size is a stopping rule, not a property of the shards (each is an
    independent rollout with its own seed), so a dataset can be grown or trained on early
    (`PretrainConfig.dataset_pairs`) without regenerating it."""
    import json

    manifest = out_dir / "manifest.json"
    if not manifest.is_file():
        return params
    try:
        stored = json.loads(manifest.read_text()).get("params", {})
    except (OSError, json.JSONDecodeError):
        return params  # the writer reports the unreadable manifest
    mine = json.loads(json.dumps(params))
    if not isinstance(stored.get("preset"), dict) or not isinstance(mine.get("preset"), dict):
        return params
    same_but_target = {**stored, "preset": {**stored["preset"], "num_pairs": 0}} == {
        **mine, "preset": {**mine["preset"], "num_pairs": 0}
    }
    return stored if same_but_target else params


def generate_dataset(
    preset: DatasetPreset,
    out_dir: Path | str,
    seed: int = 0,
    reporter: Reporter | None = None,
    dwa: DWAParams | None = None,
    overwrite: bool = False,
    device: torch.device | str = "cpu",
    robot: str = "ideal",
    labels: str = "kept",
    execute: str | None = None,
    driver: Driver | None = None,
    driver_id: str | None = None,
) -> tuple[ShardedDataset, GenerationStats]:
    """Generate (or resume, or reuse) the expert dataset of `preset` in `out_dir`.

    Shards are added until `preset.num_pairs` pairs (and `preset.min_shards` shards) are
    stored. Shards already listed in the manifest (same parameters) are kept; generation
    restarts at the next shard with its own seed `shard_seed(seed, k)`. Raises ConfigError when
    `out_dir` holds a dataset with other parameters (unless `overwrite`), and Cancelled when
    `reporter.should_stop()` turns true (after the current shard was written).

    `robot` ("ideal" or a robot name such as "go2") picks the plant that executes DWA's
    commands and, when `dwa` is None, DWA's tuning (`robot_dwa_params`); `labels` is "kept"
    or "best", `execute` "best" | "kept" | None (see `rollout_shard`). All are in the manifest: a
    dataset of another robot, labelling or execution is refused like any other parameter
    change. ConfigError for an unknown robot.

    `driver` moves the agent instead of DWA (`rollout_shard`); `driver_id` names it in the
    manifest (e.g. the driving expert's checksum) and is required with it.
    """
    reporter = reporter or NullReporter()
    if (driver is None) != (driver_id is None):
        raise ConfigError("a driver needs a driver_id for the manifest, and a driver_id a driver")
    if driver is not None and execute is not None:
        raise ConfigError(f"execute={execute!r} names what DWA executes; with a driver DWA executes nothing")
    execute = default_execute(labels) if execute is None else execute
    _check_choices(labels, execute)
    robot_dwa = robot_dwa_params(robot)  # ConfigError for an unknown robot, before any write
    dwa = dwa if dwa is not None else robot_dwa
    params = generation_params(preset, dwa, seed, robot, labels, execute)
    if driver_id is not None:  # the driver moved the agent: no DWA command was executed
        params["execute"], params["driver"] = "driver", driver_id
    params = _keep_stored_target(Path(out_dir), params)
    writer = DatasetWriter(out_dir, params, overwrite=overwrite)
    stats = GenerationStats(shards_reused=len(writer.shards))
    t0 = time.perf_counter()
    k = len(writer.shards)
    while writer.num_pairs < preset.num_pairs or k < preset.min_shards:
        if reporter.should_stop():
            raise Cancelled("dataset generation cancelled")
        ts = time.perf_counter()
        s = shard_seed(seed, k)
        roll = rollout_shard(preset, dwa, s, device, robot=robot, labels=labels, execute=execute, driver=driver)
        if len(roll.action) == 0:
            raise ConfigError(
                f"shard {k}: no {'finished' if driver is not None else 'successful DWA'} episode in {roll.steps} steps "
                f"({roll.episodes} episodes, robot {robot_label(robot)}); the preset's worlds may be too "
                "dense for it, or its episodes too short (a larger preset has more of both)"
            )
        writer.write_shard(roll.scan, roll.state, roll.action, roll.action_state, s)
        k += 1
        stats.shards_written += 1
        stats.pairs += len(roll.action)
        stats.states += len(roll.state)
        stats.episodes += roll.episodes
        stats.successes += roll.successes
        stats.env_steps += roll.env_steps
        stats.shard_seconds.append(time.perf_counter() - ts)
        stats.seconds = time.perf_counter() - t0
        reporter.metric("dataset/pairs_per_s", stats.pairs_per_second, step=writer.num_pairs)
        reporter.metric("dataset/success_rate", roll.successes / max(roll.episodes, 1), step=k)
        # done when both targets are met: num_pairs pairs and min_shards shards
        reporter.progress(
            min(writer.num_pairs / preset.num_pairs, k / preset.min_shards, 1.0),
            f"dataset shard {k}: {len(roll.action)} pairs; {writer.num_pairs} pairs in {k} shards "
            f"(target {preset.num_pairs} pairs, >= {preset.min_shards} shards; "
            f"{stats.pairs_per_second:.0f} pairs/s)",
        )
    writer.finish()
    return ShardedDataset(out_dir), stats
