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
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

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

__all__ = ["EvalReport", "EvalRequest", "evaluate", "run_evaluation"]

log = logging.getLogger(__name__)

PlantFactory = Callable[[int], Plant]
IDEAL_RADIUS = 0.2  # [m] the stage-1 circular agent, Table tab:dwa_params


@dataclass(frozen=True)
class EvalRequest:
    """What the service asks for (one `evaluate` job).

    Attributes:
        robot: built-in profile name ("go2"), "ideal", or a profile file path.
        policy: registered policy name ("dwa", ...) or a checkpoint path
            (`cenav.eval.policies.build_policy`).
        suite: suite name ("paper", "quick", "smoke") or suite JSON path (unused with
            `world`).
        seed: seed of the plants' noise.
        num_envs: cap on envs simulated at once (None: all pairs in one batch).
        device: torch device.
        world: a user's world file (.json boxes, .png / .npy occupancy grid) evaluated
            with the start–goal pairs of `pairs` instead of `suite`
            (`cenav.eval.user_suite`); None for a benchmark suite.
        resolution: metres per cell of an occupancy-grid `world`.
        pairs: the pairs JSON file of `world`.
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

    def load_suite(self) -> Suite:
        """The suite to run: the user suite of `world` + `pairs`, or `get_suite(suite)`."""
        if self.world is None:
            if self.pairs is not None:
                raise ConfigError("pairs need a world file (--world)")
            return get_suite(self.suite)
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


def _run_chunk(
    policy: Policy,
    plant: Plant,
    suite: Suite,
    idx: np.ndarray,
    device: str,
    reporter: Reporter,
    keep_trajectories: bool,
    progress: Callable[[float], None],
) -> dict[str, np.ndarray]:
    """Run the episodes `idx` (E,) of `suite` as one batch; returns per-episode arrays."""
    params = SimParams()
    dt = params.dt
    world = suite.world(device)
    sim = NavSim(world, plant, params)
    t = torch.as_tensor
    start = t(suite.start[idx], device=device)
    goal = t(suite.goal[idx], device=device)
    yaw = t(suite.yaw[idx], device=device)
    widx = t(suite.level[idx], device=device)
    shortest = t(suite.shortest[idx], dtype=torch.float32, device=device)
    budget = episode_steps(shortest, plant.limits.vx, dt)  # (E,) T_max,i / dt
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
        res = sim.step(cmd)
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

        parts.append(_run_chunk(policy, plant, suite, idx, device, reporter, keep_trajectories, progress))
    cat = {k: np.concatenate([p[k] for p in parts]) for k in ("outcome", "path_length", "steps")}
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
        robot=_robot_name(robot),
        policy=policy_name or type(policy).__name__,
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
        wall_time_s=time.perf_counter() - t0,
        trajectories=trajectories,
        achieved_velocity=achieved,
    )


def run_evaluation(request: EvalRequest, out_dir: Path, reporter: Reporter | None = None) -> EvalReport:
    """Service entry point: build the policy and suite of `request`, evaluate, and save
    `report.json` + `trajectories.npz` in `out_dir` (reported as artifacts)."""
    from cenav.eval.policies import build_policy

    reporter = reporter or NullReporter()
    suite = request.load_suite()
    policy = build_policy(request.policy, request.robot, request.device)
    reporter.params({**asdict(request), "suite_name": suite.name, "suite_version": suite.version,
                     "suite_checksum": suite.checksum})
    report = evaluate(
        policy, request.robot, suite, device=request.device, seed=request.seed,
        reporter=reporter, num_envs=request.num_envs, policy_name=request.policy,
    )
    for path in report.save(Path(out_dir)):
        reporter.artifact(path, "report" if path.suffix == ".json" else "rollouts")
    return report
