"""Speed benchmark of the full simulation step (`cenav-cli bench sim`)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import torch
from torch import Tensor

from cenav.embodiments.ideal import IdealPlant
from cenav.embodiments.plant import Plant
from cenav.errors import ConfigError
from cenav.sim.nav_sim import NavSim, SimParams
from cenav.world.forest import V1_FOREST, obstacle_forest
from cenav.world.kernels import compile_enabled
from cenav.world.world import World

__all__ = ["EngineBenchRow", "SimBenchConfig", "SimBenchResult", "run_engine_benchmark", "run_sim_benchmark"]


@dataclass(frozen=True)
class SimBenchConfig:
    """What to benchmark.

    Attributes:
        envs: parallel environments (paper §4 training: 1024).
        obstacles: boxes per world N_o (paper §4 training: 500).
        size: world side l [m] (paper §4 training: 40).
        steps: timed steps (after `warmup` untimed ones, which include compilation).
        warmup: untimed steps (at least one per padded batch size, see
            `run_sim_benchmark`; 0 disables warm-up).
        worlds: distinct worlds the envs are spread over.
        seed: world and command seed.
        robot: plant name for `cenav.embodiments.make_plant` ("ideal" for the IdealPlant).
    """

    envs: int = 1024
    obstacles: int = 500
    size: float = 40.0  # [m]
    steps: int = 100
    warmup: int = 20
    worlds: int = 16
    seed: int = 0
    robot: str = "go2"

    def __post_init__(self) -> None:
        if self.envs < 1:
            raise ConfigError(f"--envs must be >= 1, got {self.envs}")
        if self.obstacles < 0:
            raise ConfigError(f"--obstacles must be >= 0, got {self.obstacles}")
        if self.size <= 1.0:
            raise ConfigError(f"--size must be > 1 m, got {self.size}")
        if self.steps < 1:
            raise ConfigError(f"--steps must be >= 1, got {self.steps}")
        if self.warmup < 0:
            raise ConfigError(f"--warmup must be >= 0, got {self.warmup}")
        if self.worlds < 1:
            raise ConfigError(f"worlds must be >= 1, got {self.worlds}")


@dataclass(frozen=True)
class SimBenchResult:
    """Measured throughput (wall clock on this machine).

    Attributes:
        env_steps_per_s: full NavSim steps (plant + kinematics + collision + goal + scan +
            auto-reset bookkeeping) x envs per second.
        scan_env_steps_per_s: the scan alone, env-scans per second.
        step_ms / scan_ms: mean time of one batched step / scan [ms].
        plant: the plant used; note: remark (e.g. fallback plant).
        compiled: whether torch.compile kernels were enabled.
        threads: torch intra-op threads.
        k, k_sector: boxes per cell of the isotropic tier-1 list and per (cell, sector) of
            the sector lists (tier 2 of the scan).
    """

    env_steps_per_s: float
    scan_env_steps_per_s: float
    step_ms: float
    scan_ms: float
    collisions: int
    goals: int
    plant: str
    note: str
    compiled: bool
    threads: int
    k: int
    k_sector: int
    config: dict

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def _make_plant(robot: str, envs: int, seed: int) -> tuple[Plant, str]:
    try:
        from cenav.embodiments import make_plant
    except ImportError:
        return IdealPlant(envs), "cenav.embodiments.make_plant missing: IdealPlant used"
    return make_plant(robot, envs, seed=seed), ""


def _free_points(world: World, n: int, radius: float, gen: torch.Generator) -> tuple[Tensor, Tensor]:
    """n uniform points per world with clearance > radius: (W, n, 2) and (W, n) bool free."""
    W = world.num_worlds
    pts = torch.rand(W, n, 2, generator=gen) * world.extent[:, None, :]
    wi = torch.arange(W)
    free = world.clearance(pts, wi, cap=radius + 0.5) > radius + 0.05
    return pts, free


def run_sim_benchmark(cfg: SimBenchConfig) -> SimBenchResult:
    """Time `cfg.steps` NavSim steps under random commands; done envs are reset to random
    free start/goal points each step (bookkeeping included in the timing). The untimed
    warm-up steps additionally reset 1, 65, 129, 257, ... envs in turn, so that kernel
    compilation for every padded batch size happens before the clock starts; the timed
    steps see a steady state."""
    # the speed targets' reference worlds keep suite v1's boxes (U[0.2, 0.6] m, docs/DESIGN.md §3):
    # the dense 20 m / 700 case is the scan's worst case, and the README's figures stay comparable
    world = obstacle_forest(cfg.worlds, cfg.size, cfg.obstacles, seed=cfg.seed, params=V1_FOREST)
    plant, note = _make_plant(cfg.robot, cfg.envs, cfg.seed)
    sim = NavSim(world, plant, SimParams())
    gen = torch.Generator().manual_seed(cfg.seed)
    pool, free = _free_points(world, 256, plant.radius, gen)
    # per world, free pool points first: order by ~free so index < count picks free ones
    order = torch.argsort((~free).to(torch.int8), dim=1, stable=True)
    pool = torch.gather(pool, 1, order[..., None].expand(-1, -1, 2))
    counts = free.sum(1).clamp(min=1)
    E = cfg.envs
    lim = plant.limits.as_tensor()

    def draw(wi: Tensor) -> Tensor:
        j = (torch.rand(wi.shape[0], generator=gen) * counts[wi]).long()
        return pool[wi, j]

    wi = torch.randint(0, cfg.worlds, (E,), generator=gen)
    sim.reset(draw(wi), torch.rand(E, generator=gen) * 6.283, draw(wi), wi)
    # forced reset sizes 1, 65, 129, 257, ...: with the step's own resets on top they fall in
    # the padded batches 64, 128, 256, 512, ... (kernels._next_bucket)
    sizes = [1] + [min(E, (32 << j) + 1) for j in range(1, max(1, (E // 64).bit_length()))]
    warmup = max(cfg.warmup, len(sizes)) if cfg.warmup else 0
    commands = (torch.rand(warmup + cfg.steps, E, 3, generator=gen) * 2 - 1) * lim
    collisions = goals = 0
    t_total = 0.0
    for i in range(warmup + cfg.steps):  # time steps, batched over envs
        t0 = time.perf_counter()
        res = sim.step(commands[i])
        done = res.collided | res.reached
        if i < warmup:
            # warm-up also resets batches of every padded size the timed loop may meet, in
            # turn: the kernels are compiled per power-of-two batch (kernels._next_bucket)
            m = sizes[i % len(sizes)]
            done = done | (torch.randperm(E, generator=gen) < m)
        if bool(done.any()):
            w = sim.world_idx[done]
            sim.reset(draw(w), torch.rand(w.shape[0], generator=gen) * 6.283, draw(w), w, mask=done)
        dt = time.perf_counter() - t0
        if i >= warmup:
            t_total += dt
            collisions += int(res.collided.sum())
            goals += int(res.reached.sum())
    pose = sim.pose
    t0 = time.perf_counter()
    for _ in range(cfg.steps):
        world.scan(pose[:, :2], pose[:, 2], sim.world_idx)
    t_scan = time.perf_counter() - t0
    return SimBenchResult(
        env_steps_per_s=E * cfg.steps / t_total,
        scan_env_steps_per_s=E * cfg.steps / t_scan,
        step_ms=1e3 * t_total / cfg.steps,
        scan_ms=1e3 * t_scan / cfg.steps,
        collisions=collisions,
        goals=goals,
        plant=getattr(plant, "name", type(plant).__name__),
        note=note,
        compiled=compile_enabled(),
        threads=torch.get_num_threads(),
        k=world.index.k,
        k_sector=world.index.k_sector,
        config=asdict(cfg),
    )


@dataclass(frozen=True)
class EngineBenchRow:
    """Step cost of one robot on one engine (`cenav-cli bench sim --engine mujoco`).

    Attributes:
        robot: robot name.
        engine: "fast" (ControllerPlant in NavSim) or "mujoco" (MujocoPlant in MujocoNavSim).
        available: False when the robot's MuJoCo assets are not installed (`reason` says
            what to install); the figures are then 0.
        envs: environments stepped.
        env_steps_per_s_per_core: full simulation steps x envs per second on one thread.
        step_ms: mean time of one (batched) step [ms].
        reason: why a robot is unavailable, "" otherwise.
    """

    robot: str
    engine: str
    available: bool
    envs: int
    env_steps_per_s_per_core: float
    step_ms: float
    reason: str = ""


def _time_steps(sim: NavSim, world: World, cfg: SimBenchConfig, envs: int, steps: int,
                warmup: int) -> float:
    """Seconds of `steps` timed steps (after `warmup`) under random commands, done envs reset
    to random free points (bookkeeping included), envs spread over the worlds."""
    gen = torch.Generator().manual_seed(cfg.seed)
    pool, free = _free_points(world, 256, sim.plant.radius + 0.3, gen)
    order = torch.argsort((~free).to(torch.int8), dim=1, stable=True)
    pool = torch.gather(pool, 1, order[..., None].expand(-1, -1, 2))
    counts = free.sum(1).clamp(min=1)

    def draw(wi: Tensor) -> Tensor:
        j = (torch.rand(wi.shape[0], generator=gen) * counts[wi]).long()
        return pool[wi, j]

    wi = torch.randint(0, world.num_worlds, (envs,), generator=gen)
    sim.reset(draw(wi), torch.rand(envs, generator=gen) * 6.283, draw(wi), wi)
    lim = sim.plant.limits.as_tensor()
    commands = (torch.rand(warmup + steps, envs, 3, generator=gen) * 2 - 1) * lim
    total = 0.0
    for i in range(warmup + steps):  # time steps, batched over envs
        t0 = time.perf_counter()
        res = sim.step(commands[i])
        done = res.collided | res.reached
        if bool(done.any()):
            w = sim.world_idx[done]
            sim.reset(draw(w), torch.rand(w.shape[0], generator=gen) * 6.283, draw(w), w, mask=done)
        if i >= warmup:
            total += time.perf_counter() - t0
    return total


def run_engine_benchmark(
    cfg: SimBenchConfig, mujoco_envs: int = 4, mujoco_steps: int = 20
) -> list[EngineBenchRow]:
    """Per robot with a MuJoCo model (go2, hummingbird): the fast plant's step cost
    (cfg.envs envs in NavSim) next to the MuJoCo plant's (`mujoco_envs` envs in MujocoNavSim,
    the world's boxes in the physics), both on one torch thread, so the figures are per core
    (the MuJoCo plants step their envs in a Python loop on one core). The worlds are
    `obstacle_forest(cfg.worlds, cfg.size, cfg.obstacles)` for both."""
    from cenav.embodiments.controller import make_plant
    from cenav.embodiments.mujoco_plant import make_mujoco_plant, mujoco_robots
    from cenav.sim.mujoco_sim import MujocoNavSim

    if mujoco_envs < 1 or mujoco_steps < 1:
        raise ConfigError(f"--mujoco-envs and --mujoco-steps must be >= 1, got "
                          f"{mujoco_envs}, {mujoco_steps}")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        world = obstacle_forest(cfg.worlds, cfg.size, cfg.obstacles, seed=cfg.seed, params=V1_FOREST)
        rows: list[EngineBenchRow] = []
        for name, robot in mujoco_robots().items():  # a few robots
            fast = NavSim(world, make_plant(name, cfg.envs, seed=cfg.seed))
            t = _time_steps(fast, world, cfg, cfg.envs, cfg.steps, cfg.warmup)
            rows.append(EngineBenchRow(name, "fast", True, cfg.envs,
                                       cfg.envs * cfg.steps / t, 1e3 * t / cfg.steps))
            if not robot.available:
                rows.append(EngineBenchRow(name, "mujoco", False, mujoco_envs, 0.0, 0.0,
                                           robot.reason))
                continue
            plant = make_mujoco_plant(name, mujoco_envs, world=world, seed=cfg.seed)
            sim = MujocoNavSim(world, plant)
            t = _time_steps(sim, world, cfg, mujoco_envs, mujoco_steps, 1)
            rows.append(EngineBenchRow(name, "mujoco", True, mujoco_envs,
                                       mujoco_envs * mujoco_steps / t, 1e3 * t / mujoco_steps))
        return rows
    finally:
        torch.set_num_threads(threads)
