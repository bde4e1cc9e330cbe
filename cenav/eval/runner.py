"""Evaluation runner: every episode of a suite in one batch (paper §4 SR / SPL protocol).

All N pairs of a suite run at once (or in chunks of `num_envs`), each env in its level's
world. An episode ends at the first of: collision (the body overlaps a box), success
(centre within 0.3 m of the goal, no collision before) or timeout (`cenav.eval.time_limit`).
Finished envs are frozen: they get zero commands and their outcome, path length, time and
trajectory no longer change while the others continue.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from cenav import vocabulary as vocab
from cenav.embodiments.plant import Plant
from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError
from cenav.eval.metrics import LevelSummary, metrics_dict, summarise_levels
from cenav.eval.outcome import Outcome
from cenav.eval.suite import Suite, get_suite
from cenav.eval.time_limit import episode_steps
from cenav.policy import Policy
from cenav.reporting import Cancelled, NullReporter, Reporter
from cenav.sim.nav_sim import NavSim, SimParams

__all__ = ["ENGINES", "EvalReport", "EvalRequest", "assemble_report", "evaluate", "run_episodes", "run_evaluation"]

log = logging.getLogger(__name__)

PlantFactory = Callable[[int], Plant]
IDEAL_RADIUS = 0.2  # [m] the stage-1 circular agent, Table tab:dwa_params
ENGINES = vocab.ENGINES  # "fast": NavSim + ControllerPlant; "mujoco": MujocoNavSim + MujocoPlant (mujoco_runner)


@dataclass(frozen=True)
class EvalRequest:
    """What the service asks for (one `evaluate` job).

    Attributes:
        robot: built-in profile name ("go2"), "ideal", or a profile file path.
        policy: registered policy name ("dwa", ...) or a checkpoint path
            (`cenav.eval.policies.build_policy`).
        suite: suite name ("paper", "quick", "smoke") or suite JSON path (unused with
            `world`).
        seed: seed of the plants' noise and of a sampling expert's samples (GE-only, DP; a
            refiner's v_ref keeps the seed it was built with).
        num_envs: cap on envs simulated at once (None: all pairs in one batch).
        device: torch device.
        world: a user's world file (.json boxes, .png / .npy occupancy grid) evaluated
            with the start–goal pairs of `pairs` instead of `suite`
            (`cenav.eval.user_suite`); None for a benchmark suite.
        resolution: metres per cell of an occupancy-grid `world`.
        pairs: the pairs JSON file of `world`.
        engine: "fast" (the robot's ControllerPlant in NavSim) or "mujoco" (the MuJoCo robot
            `robot` in MujocoNavSim, `cenav.eval.mujoco_runner`; a benchmark suite only).
        pairs_per_level: evaluate only the first N pairs of each level (None: all).
        workers: with engine "mujoco", processes the episodes are split over (None: 2).
        profile: with engine "mujoco", the profile (name or file) the policy is built for
            (DWA tuning, baselines); None: the MuJoCo robot's own limits and radius
            (`cenav.eval.mujoco_runner.mujoco_profile`).
    """

    robot: str = "go2"
    policy: str = "dwa"
    suite: str = "paper"
    seed: int = 0
    num_envs: int | None = None
    device: str = "cpu"
    world: str | None = None
    resolution: float | None = None
    pairs: str | None = None
    engine: str = "fast"
    pairs_per_level: int | None = None
    resolution: float | None = None
    workers: int | None = None
    profile: str | None = None

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.engine == "fast" and (self.workers is not None or self.profile is not None):
            raise ConfigError("workers and profile go with engine 'mujoco' (the fast engine batches all envs in one process)")
        if self.engine == "mujoco" and self.world is not None:
            raise ConfigError("engine 'mujoco' runs the benchmark suites, not a user world")
        if self.engine == "mujoco" and self.device != "cpu":
            raise ConfigError(f"engine 'mujoco' steps MuJoCo and its policies on the CPU, one process per worker; "
                              f"device {self.device!r} is for the fast engine")
        if self.workers is not None and self.workers < 1:
            raise ConfigError(f"workers must be >= 1 processes, got {self.workers}")
        if self.pairs_per_level is not None and self.world is not None:
            raise ConfigError("pairs per level cut a benchmark suite, not a user world's pairs")

    def load_suite(self) -> Suite:
        """The suite to run: the user suite of `world` + `pairs`, or `get_suite(suite)` (cut to
        its first `pairs_per_level` pairs per level when set)."""
        if self.world is None:
            if self.pairs is not None:
                raise ConfigError("pairs need a world file (--world)")
            suite = get_suite(self.suite)
            return suite if self.pairs_per_level is None else suite.first_pairs(self.pairs_per_level)
        if self.pairs is None:
            raise ConfigError("a world file needs its start-goal pairs (--pairs)")
        from cenav.embodiments.profiles import resolve_profile
        from cenav.eval.user_suite import load_user_suite

        profile = resolve_profile(self.robot)
        radius = IDEAL_RADIUS if profile is None else float(profile.radius)
        return load_user_suite(self.world, self.pairs, radius, self.resolution)


@dataclass(frozen=True)
class EvalReport:
    """Results of one evaluation.

    Attributes:
        suite, suite_checksum, robot, policy, seed: what was evaluated.
        suite_version: the suite's version (v2: the calibrated benchmark).
        level: (N,) level index of each episode; level_obstacles: N_o per level.
        outcome: (N,) int8 `Outcome` values.
        path_length: (N,) p_i travelled by the centre [m].
        shortest: (N,) ℓ_i [m].
        time: (N,) episode duration [s].
        steps: (N,) control steps of each episode.
        levels: per-level summaries; metrics: {"sr_no100", "spl_no100", ..., "msr", "mspl"}.
        trajectories: (N, T+1, 3) float16 poses (x, y, yaw), valid up to steps[i]
            (later rows repeat the last pose), or None.
        wall_time_s: wall-clock of the run [s].
        achieved_velocity: {"vx": [min, max], "vy": ..., "vyaw": ...} of the plant's achieved
            body velocity over every running step of every episode [m/s, m/s, rad/s] (a
            robot without an axis shows [0, 0] there), or None.
        engine: "fast" or "mujoco" (cenav.eval.mujoco_runner).
        pairs_per_level: N when the suite was cut to its first N pairs per level, else None.
        resolution: metres per cell of a user's occupancy-grid world, else None
            (`cenav.viz.run_report` rebuilds the world from it).
    """

    suite: str
    suite_checksum: str
    robot: str
    policy: str
    seed: int
    level: np.ndarray
    level_obstacles: tuple[int, ...]
    outcome: np.ndarray
    path_length: np.ndarray
    shortest: np.ndarray
    time: np.ndarray
    steps: np.ndarray
    levels: list[LevelSummary]
    metrics: dict[str, float]
    wall_time_s: float
    trajectories: np.ndarray | None = field(default=None, repr=False)
    suite_version: int | None = None
    achieved_velocity: dict[str, list[float]] | None = None
    engine: str = "fast"
    pairs_per_level: int | None = None
    resolution: float | None = None

    def to_json(self) -> dict[str, object]:
        """Summary and per-episode table (no trajectories) as a JSON-serialisable dict."""
        episodes = [
            {
                "index": i,
                "level": int(self.level[i]),
                "num_obstacles": int(self.level_obstacles[int(self.level[i])]),
                "outcome": Outcome(int(self.outcome[i])).label,
                "path_length": float(self.path_length[i]),
                "shortest": float(self.shortest[i]),
                "time": float(self.time[i]),
            }
            for i in range(self.outcome.shape[0])  # reporting only
        ]
        return {
            "suite": self.suite,
            "suite_version": self.suite_version,
            "suite_checksum": self.suite_checksum,
            "pairs_per_level": self.pairs_per_level,
            **({"resolution": self.resolution} if self.resolution is not None else {}),
            "engine": self.engine,
            "robot": self.robot,
            "policy": self.policy,
            "seed": self.seed,
            "metrics": self.metrics,
            "levels": [asdict(lv) for lv in self.levels],
            "wall_time_s": self.wall_time_s,
            "achieved_velocity": self.achieved_velocity,
            "episodes": episodes,
        }

    def save(self, out_dir: Path) -> list[Path]:
        """Write `report.json` (and `trajectories.npz` when kept) into `out_dir`."""
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = [out_dir / "report.json"]
        paths[0].write_text(json.dumps(self.to_json(), indent=1))
        if self.trajectories is not None:
            paths.append(out_dir / "trajectories.npz")
            np.savez_compressed(
                paths[1], trajectories=self.trajectories, steps=self.steps,
                outcome=self.outcome, level=self.level,
            )
        return paths


def _make_plant(robot: str | Path | RobotProfile | PlantFactory, n: int, device: str, seed: int) -> Plant:
    if callable(robot) and not isinstance(robot, RobotProfile):
        return robot(n)
    from cenav.embodiments.controller import make_plant

    return make_plant(robot, n, device=device, seed=seed)


def _robot_name(robot: object) -> str:
    if isinstance(robot, RobotProfile):
        return robot.name
    if isinstance(robot, str | Path):
        return str(robot)
    return getattr(robot, "__name__", type(robot).__name__)


def run_episodes(
    policy: Policy,
    plant: Plant,
    suite: Suite,
    idx: np.ndarray,
    device: str,
    reporter: Reporter,
    keep_trajectories: bool,
    progress: Callable[[float], None],
    sim_type: type[NavSim] = NavSim,
    max_steps: int | None = None,
) -> dict[str, np.ndarray]:
    """Run the episodes `idx` (E,) of `suite` as one batch of E envs of `plant` in a
    `sim_type` (NavSim, or MujocoNavSim for a MujocoPlant).

    Args:
        max_steps: cap on every episode's step budget T_max,i / dt (None: no cap; tests).
    Returns:
        {"outcome": (E,) int8, "path_length": (E,) float64 [m], "steps": (E,) int64,
        "velocity_min", "velocity_max": (E, 3) float32, ["trajectories": (E, T+1, 3) float16]}.
    """
    params = SimParams()
    dt = params.dt
    world = suite.world(device)
    sim = sim_type(world, plant, params)
    t = torch.as_tensor
    start = t(suite.start[idx], device=device)
    goal = t(suite.goal[idx], device=device)
    yaw = t(suite.yaw[idx], device=device)
    widx = t(suite.level[idx], device=device)
    shortest = t(suite.shortest[idx], dtype=torch.float32, device=device)
    budget = episode_steps(shortest, plant.limits.vx, dt)  # (E,) T_max,i / dt
    if max_steps is not None:
        budget = budget.clamp_max(int(max_steps))
    T = int(budget.max())
    E = idx.shape[0]
    obs = sim.reset(start, yaw, goal, widx)
    policy.reset()
    outcome = torch.zeros(E, dtype=torch.int8, device=device)  # Outcome.RUNNING
    path = torch.zeros(E, dtype=torch.float64, device=device)
    steps = torch.zeros(E, dtype=torch.long, device=device)
    traj = torch.empty(T + 1, E, 3, device=device) if keep_trajectories else None
    if traj is not None:
        traj[0] = sim.pose
    zero = torch.zeros(E, 3, device=device)
    v_min = torch.full((E, 3), torch.inf, device=device)  # achieved velocity range while running
    v_max = torch.full((E, 3), -torch.inf, device=device)
    for k in range(T):
        if reporter.should_stop():
            raise Cancelled("evaluation cancelled")
        active = outcome == Outcome.RUNNING
        # Plan only for running episodes: finished ones stand still (zero command), which
        # also saves their planning cost (DWA: 343 candidates x 10 clearance points each).
        cmd = zero.clone()
        cmd[active] = policy.act(obs.subset(active)).to(cmd.dtype)
        prev = sim.pose[:, :2].clone()
        res = sim.step(cmd, active)  # MujocoNavSim leaves finished episodes' physics still
        obs = res.obs
        v_min = torch.where(active[:, None], torch.minimum(v_min, res.velocity), v_min)
        v_max = torch.where(active[:, None], torch.maximum(v_max, res.velocity), v_max)
        # p_i += ||x_{k+1} - x_k|| while running
        path += torch.where(active, torch.linalg.vector_norm(sim.pose[:, :2] - prev, dim=1), 0.0).double()
        steps += active.long()
        collided = active & res.collided
        reached = active & res.reached & ~res.collided
        timeout = active & ~collided & ~reached & (steps >= budget)
        outcome[collided] = Outcome.COLLISION
        outcome[reached] = Outcome.SUCCESS
        outcome[timeout] = Outcome.TIMEOUT
        if traj is not None:
            traj[k + 1] = torch.where(active[:, None], sim.pose, traj[k])
        running = int((outcome == Outcome.RUNNING).sum())
        if k % 10 == 0 or running == 0:
            progress((k + 1) / T if running else 1.0)
        if running == 0:
            if traj is not None:
                traj = traj[: k + 2]
            break
    out = {
        "outcome": outcome.cpu().numpy(),
        "path_length": path.cpu().numpy(),
        "steps": steps.cpu().numpy(),
        "velocity_min": v_min.cpu().numpy(),
        "velocity_max": v_max.cpu().numpy(),
    }
    if traj is not None:
        out["trajectories"] = traj.transpose(0, 1).to(torch.float16).cpu().numpy()
    return out


def evaluate(
    policy: Policy,
    robot: str | Path | RobotProfile | PlantFactory,
    suite: Suite | str,
    *,
    device: str = "cpu",
    seed: int = 0,
    reporter: Reporter | None = None,
    keep_trajectories: bool = True,
    num_envs: int | None = None,
    policy_name: str = "",
) -> EvalReport:
    """Evaluate `policy` on every pair of `suite` with the robot's plant.

    Args:
        policy: batched policy; `reset()` is called at the start of each batch.
        robot: profile name / file / RobotProfile (plant from `make_plant`, seeded by
            `seed`), or a factory num_envs -> Plant.
        suite: a Suite or its name.
        num_envs: cap on envs per batch (None: all N pairs at once).
        policy_name: label stored in the report.
    Returns:
        EvalReport with per-episode outcomes and `metrics` (sr_no*, spl_no*, msr, mspl).
    Raises:
        Cancelled: when `reporter.should_stop()` turns true (checked every step).
    """
    reporter = reporter or NullReporter()
    if isinstance(suite, str):
        suite = get_suite(suite)
    N = suite.num_pairs
    cap = N if num_envs is None else int(num_envs)
    if cap < 1:
        raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
    t0 = time.perf_counter()
    chunks = [np.arange(i, min(N, i + cap)) for i in range(0, N, cap)]
    parts = []
    for c, idx in enumerate(chunks):  # usually one chunk
        plant = _make_plant(robot, idx.shape[0], device, seed + c)

        def progress(f: float, c: int = c) -> None:
            reporter.progress((c + f) / len(chunks), f"evaluating batch {c + 1}/{len(chunks)}")

        parts.append(run_episodes(policy, plant, suite, idx, device, reporter, keep_trajectories, progress))
    return assemble_report(parts, suite, robot=_robot_name(robot), policy=policy_name or type(policy).__name__,
                           seed=seed, wall_time_s=time.perf_counter() - t0, reporter=reporter)


def assemble_report(
    parts: list[dict[str, np.ndarray]],
    suite: Suite,
    *,
    robot: str,
    policy: str,
    seed: int,
    wall_time_s: float,
    reporter: Reporter,
    engine: str = "fast",
    pairs_per_level: int | None = None,
) -> EvalReport:
    """The EvalReport of `suite` from the `run_episodes` outputs of its episodes, in episode
    order (concatenated: episode i of the suite is row i); reports the metrics and the end
    of the run to `reporter`. A part with "trajectories" pads shorter ones with their last pose."""
    cat = {k: np.concatenate([p[k] for p in parts]) for k in ("outcome", "path_length", "steps")}
    keep_trajectories = all("trajectories" in p for p in parts)
    trajectories = None
    if keep_trajectories:
        T = max(p["trajectories"].shape[1] for p in parts)
        padded = [np.concatenate([p["trajectories"], np.repeat(p["trajectories"][:, -1:], T - p["trajectories"].shape[1], 1)], 1)
                  for p in parts]
        trajectories = np.concatenate(padded)
    v_lo = np.concatenate([p["velocity_min"] for p in parts]).min(axis=0)
    v_hi = np.concatenate([p["velocity_max"] for p in parts]).max(axis=0)
    achieved = {n: [float(v_lo[i]), float(v_hi[i])] for i, n in enumerate(("vx", "vy", "vyaw"))}
    dt = SimParams().dt
    success = cat["outcome"] == Outcome.SUCCESS
    levels = summarise_levels(
        suite.level, suite.levels, success, cat["outcome"] == Outcome.COLLISION,
        suite.shortest, cat["path_length"],
    )
    metrics = metrics_dict(levels)
    for name, value in metrics.items():
        reporter.metric(name, value)
    reporter.progress(1.0, "evaluation done")
    return EvalReport(
        suite=suite.name,
        suite_checksum=suite.checksum,
        suite_version=suite.version,
        robot=robot,
        policy=policy,
        seed=seed,
        level=suite.level.copy(),
        level_obstacles=tuple(suite.levels),
        outcome=cat["outcome"],
        path_length=cat["path_length"],
        shortest=suite.shortest.copy(),
        time=cat["steps"] * dt,
        steps=cat["steps"],
        levels=levels,
        metrics=metrics,
        wall_time_s=wall_time_s,
        trajectories=trajectories,
        achieved_velocity=achieved,
        engine=engine,
        pairs_per_level=pairs_per_level,
    )


def run_evaluation(request: EvalRequest, out_dir: Path, reporter: Reporter | None = None) -> EvalReport:
    """Service entry point: build the policy and suite of `request`, evaluate, and save
    `report.json` + `trajectories.npz` in `out_dir` (reported as artifacts)."""
    from cenav.eval.policies import build_policy

    reporter = reporter or NullReporter()
    suite = request.load_suite()
    from cenav.eval.suite import robot_radius_warning

    # a user world is selected at the robot's own radius: it never warns
    warning = robot_radius_warning(suite, request.robot) if request.engine == "fast" else None
    if warning:
        log.warning(warning)
    if request.engine == "mujoco":
        from cenav.eval.mujoco_runner import evaluate_mujoco

        reporter.params({**asdict(request), "suite_name": suite.name, "suite_version": suite.version,
                         "suite_checksum": suite.checksum})
        report = evaluate_mujoco(
            request.policy, request.robot, suite, seed=request.seed,
            workers=2 if request.workers is None else request.workers,
            num_envs=request.num_envs, reporter=reporter, profile=request.profile,
            pairs_per_level=request.pairs_per_level,
        )
    else:
        policy = build_policy(request.policy, request.robot, request.device)
        if hasattr(policy, "reseed"):  # a sampling expert (GE-only, DP): the seed draws its samples too
            policy.reseed(request.seed)
        reporter.params({**asdict(request), "suite_name": suite.name, "suite_version": suite.version,
                         "suite_checksum": suite.checksum})
        report = evaluate(
            policy, request.robot, suite, device=request.device, seed=request.seed,
            reporter=reporter, num_envs=request.num_envs, policy_name=request.policy,
        )
        if request.pairs_per_level is not None:
            report = replace(report, pairs_per_level=request.pairs_per_level)
    if request.world is not None and request.resolution is not None:  # a grid world: the viewer rebuilds it
        report = replace(report, resolution=float(request.resolution))
    for path in report.save(Path(out_dir)):
        reporter.artifact(path, "report" if path.suffix == ".json" else "rollouts")
    return report
