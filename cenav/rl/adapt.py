"""Stage-2 runner: adapt a refiner to one robot with guided PPO (paper §3.4), resumably.

`adapt(config, out_dir, reporter)` owns the loop: rollouts through the robot's plant with a
frozen expert sampling one v_ref per env per step, the PPO update with λ(iteration), world
refreshes, periodic checkpoints (out_dir/checkpoints/last.pt), periodic validation on a
small fixed suite, and the ETT read-out.

Budget rules (stated here because the paper is silent):
- exactly one of `minutes`, `iterations` is > 0;
- with `iterations` = N the λ breakpoints follow `LambdaSchedule.for_budget(N)`;
- with `minutes` the planned N is estimated after `estimate_after` iterations as
  floor(budget_s / mean iteration time) (training time only) and then frozen — it is saved
  in the checkpoint so a resumed run keeps the same schedule; λ is 0.5 until then.
- ETT = training wall-clock seconds (rollouts + updates, validation excluded), accumulated
  across resumes; `time_to_90_s` = training time at which validation SR first reached 90 %
  of its final value.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from cenav.errors import ConfigError
from cenav.models.precision import uses_bf16
from cenav.reporting import Cancelled, NullReporter, Reporter
from cenav.rl.checkpoint import load_checkpoint, save_checkpoint
from cenav.rl.env import EnvParams, NavEnv, cenav_reward_fn
from cenav.rl.guidance import LambdaSchedule, guidance_scale
from cenav.rl.navrl import navrl_reward_fn
from cenav.rl.policy import RefinerPolicy, bf16_linear_copy, sample_reference
from cenav.rl.ppo import PPO, PPOConfig, StopRequested
from cenav.rl.refiner import ActorCritic, RefinerParams
from cenav.rl.variants import Variant, get_variant

__all__ = ["AdaptConfig", "AdaptResult", "TrainingRun", "adapt", "time_to_fraction"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AdaptConfig:
    """One stage-2 training run.

    Attributes:
        robot: robot profile name or profile file path ("go2", "spot", ...).
        variant: training recipe (cenav, pure-rl, regr-rl, dp-rl, lambda-0.5, navrl).
        expert: the stage-1 expert (guided variants only): a checkpoint path or a shipped
            General Expert by name ("ge-velflow", `cenav.models.shipped`).
        minutes: training budget in minutes of training wall-clock (or 0).
        iterations: training budget in PPO iterations (or 0); exactly one of the two > 0.
        num_envs: parallel envs (paper §4.1: 1024).
        steps_per_iteration: rollout length per env per iteration (ours, rsl_rl-style 24).
        seed: seeds worlds, starts, policy init and sampling.
        device: torch device.
        validation_suite: suite of the periodic validation ("quick"); "" disables it.
        validation_every: validate every this many iterations (and at the end); 0 = only end.
        final_suite: suite of an optional final evaluation ("" = none).
        checkpoint_every: write last.pt every this many iterations.
        world_refresh_every: replace part of the world pool every this many iterations.
        reward_scale: the PPO sees reward * reward_scale (ours: keeps values O(10); the
            logged reward terms are unscaled).
        estimate_after: iterations timed before a minutes budget fixes the planned N.
        expert_bf16: sample v_ref under bf16 autocast on a CPU with native bf16 (ours:
            ~1.5x faster VelFlow sampling during training there; fp32 elsewhere, and
            deployment samples in fp32).
        env: environment settings; ppo: PPO hyper-parameters; refiner: network settings.
    """

    robot: str = "go2"
    variant: str = "cenav"
    expert: str | None = None
    minutes: float = 0.0
    iterations: int = 0
    num_envs: int = 1024  # paper §4.1
    steps_per_iteration: int = 24  # ours
    seed: int = 0
    device: str = "cpu"
    validation_suite: str = "quick"
    validation_every: int = 50
    final_suite: str = ""
    checkpoint_every: int = 10
    world_refresh_every: int = 50
    reward_scale: float = 0.02  # ours
    estimate_after: int = 3
    expert_bf16: bool = True  # ours
    env: EnvParams = field(default_factory=EnvParams)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    refiner: RefinerParams = field(default_factory=RefinerParams)

    def validate(self) -> Variant:
        """Check the user-facing fields before any training starts, in this order: robot,
        variant, expert (a shipped name or an existing file, of the variant's kind), the
        suites (known names, or .json files that parse as suites), budgets and counts. Cheap:
        reads a profile file, the shipped manifest and a user's suite file at most, never a
        checkpoint or a built-in suite.
        Returns the variant. Raises ConfigError."""
        from cenav.embodiments.profiles import resolve_profile
        from cenav.eval.suite import SUITES, get_suite
        from cenav.models.shipped import expert_path, find_shipped, shipped_experts

        resolve_profile(self.robot)  # "unknown robot 'x'; known: ..." or the profile file's error
        variant = get_variant(self.variant)
        if variant.uses_expert and not self.expert:
            raise ConfigError(f"variant {variant.name!r} needs a {variant.expert_kind} expert checkpoint (--expert)")
        if variant.uses_expert and self.expert != "<in-memory>":  # `adapt(..., expert=module)` loads no file
            shipped = find_shipped(str(self.expert))
            if shipped is not None and shipped.kind != variant.expert_kind:
                raise ConfigError(f"variant {variant.name!r} needs a {variant.expert_kind} expert; shipped expert "
                                  f"{shipped.name!r} is a {shipped.kind} expert")
            if shipped is None and not expert_path(str(self.expert)).is_file():
                known = ", ".join(e.name for e in shipped_experts()) or "none"
                what = "holds no expert.pt" if Path(str(self.expert)).is_dir() else "does not exist"
                raise ConfigError(f"expert checkpoint {self.expert} {what} (a checkpoint file, a pretrain "
                                  f"folder, or a shipped expert: {known})")
        for name in ("validation_suite", "final_suite"):
            suite = getattr(self, name)
            if suite and suite not in SUITES and not (Path(suite).suffix == ".json" and Path(suite).is_file()):
                raise ConfigError(f"{name}: unknown suite {suite!r} (built-in: {', '.join(SUITES)}; "
                                  "or a suite .json file)")
            if suite and suite not in SUITES:  # a file: parsed and its checksum checked now, not after training
                try:
                    get_suite(suite)
                except ConfigError as exc:
                    raise ConfigError(f"{name}: {exc}") from exc
        if math.isnan(self.minutes) or self.minutes < 0 or self.iterations < 0:
            raise ConfigError(f"the budget must be positive (minutes={self.minutes}, iterations={self.iterations})")
        if (self.minutes > 0) == (self.iterations > 0):
            raise ConfigError("give exactly one training budget > 0: minutes or iterations")
        for name in ("num_envs", "steps_per_iteration", "checkpoint_every", "world_refresh_every", "estimate_after"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.validation_every < 0 or self.reward_scale <= 0:
            raise ConfigError("validation_every must be >= 0 and reward_scale > 0")
        return variant


@dataclass(frozen=True)
class AdaptResult:
    """Outcome of `adapt`.

    Attributes:
        checkpoint: path of the final refiner checkpoint (out_dir/checkpoints/last.pt).
        ett_s: training wall-clock [s] (ETT, paper §4.1).
        time_to_90_s: training time at which validation SR first reached 90 % of its final
            value [s] (None without validation).
        iterations: iterations completed in total.
        metrics: final metrics ("val/sr", "val/spl", "ett_s", ... and a final suite's).
        history: validation points {"iteration", "time_s", "sr", "spl"}.
    """

    checkpoint: Path
    ett_s: float
    time_to_90_s: float | None
    iterations: int
    metrics: dict[str, float]
    history: list[dict[str, float]]


def time_to_fraction(history: list[dict[str, float]], fraction: float = 0.9) -> float | None:
    """First "time_s" whose "sr" >= fraction * final SR (None if history is empty)."""
    if not history:
        return None
    target = fraction * history[-1]["sr"]
    return next(h["time_s"] for h in history if h["sr"] >= target)


def _load_expert(config: AdaptConfig, variant: Variant, device: str) -> torch.nn.Module | None:
    if not variant.uses_expert:
        return None
    from cenav.models.checkpoint import load_expert
    from cenav.models.shipped import expert_path

    # a shipped General Expert by name ("ge-velflow") or a checkpoint path
    expert = load_expert(expert_path(config.expert), expect_kind=variant.expert_kind, device=device)
    for p in expert.parameters():
        p.requires_grad_(False)
    return expert.eval()


class TrainingRun:
    """State of one (possibly resumed) training run; `adapt` drives it (also used by
    `bench train`). `expert` overrides loading `config.expert`."""

    def __init__(self, config: AdaptConfig, variant: Variant, out_dir: Path,
                 expert: torch.nn.Module | None = None) -> None:
        from cenav.embodiments.controller import make_plant
        from cenav.embodiments.profiles import resolve_profile

        self.config, self.variant, self.out_dir = config, variant, out_dir
        # the robot by its profile name: a user robot's profile file lies in each job's own
        # folder, so the path differs between a run and its continuation (a retry)
        self.robot_name = "ideal" if config.robot == "ideal" else resolve_profile(config.robot).name
        self.ckpt_dir = out_dir / "checkpoints"
        self.last = self.ckpt_dir / "last.pt"
        dev = config.device
        torch.manual_seed(config.seed)
        self.plant = make_plant(config.robot, config.num_envs, device=dev, seed=config.seed)
        reward = (navrl_reward_fn(self.plant) if variant.reward == "navrl"
                  else cenav_reward_fn(self.plant, config.env.sim.dt))
        self.env = NavEnv(self.plant, config.env, reward, seed=config.seed, device=dev)
        self.expert = expert if expert is not None else _load_expert(config, variant, dev)
        # v_ref is sampled under bf16 autocast on CPU: from a copy with the casts made once
        self._sampler = (bf16_linear_copy(self.expert) if self.expert is not None and self._expert_bf16
                         else self.expert)
        refiner_params = dataclasses.replace(config.refiner, use_reference=variant.uses_expert)
        self.model = ActorCritic(self.plant.limits, refiner_params).to(dev)
        scale = guidance_scale(self.plant.limits)
        self.ppo = PPO(self.model, config.ppo, config.num_envs, config.steps_per_iteration,
                       config.env.sim.num_rays, scale, device=dev)
        self.ref_generator = torch.Generator(device=dev).manual_seed(config.seed + 1)
        self.iteration = 0
        self.elapsed_s = 0.0
        self.planned: int | None = config.iterations if config.iterations > 0 else None
        self.schedule: LambdaSchedule | None = variant.schedule(self.planned) if self.planned else None
        self.history: list[dict[str, float]] = []
        self._iter_times: list[float] = []

    # ------------------------------------------------------------- persistence
    def save(self) -> Path:
        """Write last.pt (model, optimiser, iteration, RNG, λ schedule, elapsed time)."""
        cfg = self.config
        from cenav.models.shipped import expert_path

        source = expert_path(cfg.expert or "")
        has_file = self.expert is not None and source.is_file()
        payload: dict[str, Any] = {
            "robot": cfg.robot, "robot_name": self.robot_name, "variant": cfg.variant,
            "limits": self.plant.limits.axes(),  # per axis s or (lo, hi): VelocityLimits(*axes)
            "refiner_params": dataclasses.asdict(self.model.params),
            "model": self.model.state_dict(), "optimizer": self.ppo.optimizer.state_dict(),
            "iteration": self.iteration, "planned_iterations": self.planned,
            "schedule": dataclasses.asdict(self.schedule) if self.schedule else None,
            "elapsed_s": self.elapsed_s, "history": self.history,
            "rng": self._rng_state(),
            "world_seed": self.env._world_seed,
            "expert_file": "expert.pt" if has_file else None,
            "expert_kind": self.variant.expert_kind,
            "config": dataclasses.asdict(cfg),
        }
        if has_file and not (self.ckpt_dir / "expert.pt").exists():
            self.ckpt_dir.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, self.ckpt_dir / "expert.pt")
        return save_checkpoint(self.last, payload)

    def resume(self) -> bool:
        """Restore from out_dir/checkpoints/last.pt if present; ConfigError on a mismatch."""
        if not self.last.exists():
            return False
        p = load_checkpoint(self.last)
        cfg = self.config
        robot = p.get("robot_name", p["robot"])  # checkpoints before 2026-12-21: the argument as given
        same_robot = robot == self.robot_name or p["robot"] == cfg.robot
        if not same_robot or p["variant"] != cfg.variant:
            raise ConfigError(
                f"{self.out_dir} holds a run of robot {robot!r}, variant {p['variant']!r}, not robot "
                f"{self.robot_name!r}, variant {cfg.variant!r}; choose another --out"
            )
        self.model.load_state_dict(p["model"])
        self.ppo.optimizer.load_state_dict(p["optimizer"])
        self.iteration, self.elapsed_s = int(p["iteration"]), float(p["elapsed_s"])
        self.planned, self.history = p["planned_iterations"], list(p["history"])
        self.schedule = LambdaSchedule(**p["schedule"]) if p["schedule"] else None
        self._set_rng_state(p["rng"])
        self.env._world_seed = int(p["world_seed"])
        return True

    def _rng_state(self) -> dict[str, torch.Tensor]:
        """Every RNG an iteration draws from (torch's global one, the env's, PPO's minibatch
        order, the expert's v_ref samples)."""
        return {"torch": torch.get_rng_state(), "env": self.env.generator.get_state(),
                "ppo": self.ppo.generator.get_state(), "ref": self.ref_generator.get_state()}

    def _set_rng_state(self, rng: dict[str, torch.Tensor]) -> None:
        torch.set_rng_state(rng["torch"])
        self.env.generator.set_state(rng["env"])
        self.ppo.generator.set_state(rng["ppo"])
        self.ref_generator.set_state(rng["ref"])

    # ------------------------------------------------------------- training
    def guide_weight(self) -> float:
        """λ(iteration); the schedule's start value until a minutes budget fixed N."""
        if not self.variant.uses_expert:
            return 0.0
        if self.schedule is None:
            return LambdaSchedule().start if self.variant.curriculum else self.variant.static_lambda
        return self.schedule(self.iteration)

    def reference(self, scan: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """v_ref (E, 3) from the frozen expert, one fresh sample per env (zeros without)."""
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self._expert_bf16):
            return sample_reference(self._sampler, scan, state, self.ref_generator).float()

    @property
    def _expert_bf16(self) -> bool:
        """Whether v_ref is sampled under bf16 autocast (`expert_bf16`, on a CPU with native
        bf16 only: `cenav.models.precision.uses_bf16`)."""
        return torch.device(self.config.device).type == "cpu" and uses_bf16(self.config.expert_bf16, "cpu")

    def collect(self, stop: Callable[[], bool] | None = None) -> dict[str, float]:
        """One rollout of T steps x E envs; returns mean reward terms and episode stats.
        `stop` (optional) is polled before every step (`StopRequested` once true)."""
        env, ppo, cfg = self.env, self.ppo, self.config
        scan, state = env.observe()
        sums: dict[str, float] = {}
        ended = successes = collisions = 0
        ep_return = 0.0
        for _ in range(cfg.steps_per_iteration):  # loop over time; envs are batched
            if stop is not None and stop():
                raise StopRequested
            v_ref = self.reference(scan, state)
            command = ppo.act(scan, state, v_ref)
            out = env.step(command)
            truncated = out.timeout | (out.reached if self.variant.reward == "navrl" else torch.zeros_like(out.reached))
            ppo.process_env_step(out.reward * cfg.reward_scale, out.done, truncated)
            for k, v in out.terms.items():
                sums[k] = sums.get(k, 0.0) + float(v.mean())
            n_done = int(out.done.sum())
            if n_done:
                ended += n_done
                successes += int(out.reached.sum())
                collisions += int(out.collided.sum())
                ep_return += float(out.episode_return[out.done].sum())
            scan, state = out.scan, out.state
        ppo.compute_returns(scan, state, self.reference(scan, state))
        T = cfg.steps_per_iteration
        stats = {f"reward/{k}": v / T for k, v in sums.items()}
        stats["reward/total"] = sum(stats.values())
        stats["train/episodes"] = float(ended)
        if ended:
            stats["train/success_rate"] = successes / ended
            stats["train/collision_rate"] = collisions / ended
            stats["train/episode_return"] = ep_return / ended
        return stats

    def train_iteration(self, stop: Callable[[], bool] | None = None) -> dict[str, float]:
        """Rollout + PPO update; returns the iteration's metrics.

        `stop` (optional, e.g. `Reporter.should_stop`) is polled before every env step and
        every minibatch step, so a cancel is honoured within one of them rather than after
        the whole iteration (one thread, 1024 envs: about 10 s). Once it is true the
        iteration is abandoned: the model, the optimiser and the RNGs return to their state
        at its start, its time is not counted, last.pt is written (so it equals a checkpoint
        taken after the previous iteration) and `Cancelled` is raised.
        """
        t0 = time.perf_counter()
        rng = self._rng_state() if stop is not None else None
        weights = None
        try:
            lam = self.guide_weight()
            metrics = self.collect(stop)
            t1 = time.perf_counter()
            if stop is not None:  # only the update changes them; the copy takes ~15 ms here
                weights = ({k: v.detach().clone() for k, v in self.model.state_dict().items()},
                           copy.deepcopy(self.ppo.optimizer.state_dict()))
            metrics.update(self.ppo.update(lam, stop))
        except StopRequested:
            assert rng is not None
            self._set_rng_state(rng)
            if weights is not None:
                self.model.load_state_dict(weights[0])
                self.ppo.optimizer.load_state_dict(weights[1])
            self.ppo.storage.clear()
            self.save()
            raise Cancelled(f"adapt cancelled during iteration {self.iteration + 1}, which was abandoned; "
                            f"the checkpoint holds iteration {self.iteration}") from None
        t2 = time.perf_counter()
        if (self.iteration + 1) % self.config.world_refresh_every == 0:
            self.env.refresh_worlds()
        dt = time.perf_counter() - t0
        self.elapsed_s += dt
        self._iter_times.append(dt)
        metrics["lambda"] = lam
        metrics["time/collect_s"] = t1 - t0
        metrics["time/update_s"] = t2 - t1
        metrics["time/env_steps_per_s"] = self.config.num_envs * self.config.steps_per_iteration / dt
        self.iteration += 1
        self._maybe_plan()
        return metrics

    def _maybe_plan(self) -> None:
        """Minutes budget: after `estimate_after` timed iterations fix N = budget / t_iter."""
        if self.planned is not None or len(self._iter_times) < self.config.estimate_after:
            return
        mean_t = sum(self._iter_times) / len(self._iter_times)
        self.planned = max(self.iteration + 1, int(self.config.minutes * 60.0 / mean_t))
        self.schedule = self.variant.schedule(self.planned)
        _log.info("minutes budget: %.2f s/iteration -> planned %d iterations", mean_t, self.planned)

    def finished(self) -> bool:
        """Whether the budget is spent."""
        if self.config.iterations > 0:
            return self.iteration >= self.config.iterations
        return self.elapsed_s >= self.config.minutes * 60.0

    def progress(self) -> float:
        """Completed fraction of the budget."""
        if self.config.iterations > 0:
            return min(1.0, self.iteration / self.config.iterations)
        return min(1.0, self.elapsed_s / (self.config.minutes * 60.0))

    def policy(self) -> RefinerPolicy:
        """The current deterministic policy (for validation)."""
        return RefinerPolicy(self.model, self.expert, seed=self.config.seed)

    def validate(self, reporter: Reporter) -> dict[str, float]:
        """Validation on the configured suite; appends to the history and logs val/*."""
        from cenav.rl.validation import validate_policy

        was_training = self.model.training
        try:
            res = validate_policy(self.policy(), self.config.robot, self.config.validation_suite,
                                  seed=self.config.seed, device=self.config.device, reporter=reporter)
        except Cancelled:
            self.save()
            raise
        finally:
            self.model.train(was_training)
        point = {"iteration": float(self.iteration), "time_s": self.elapsed_s, "sr": res["sr"], "spl": res["spl"]}
        self.history.append(point)
        reporter.metric("val/sr", res["sr"], step=self.iteration)
        reporter.metric("val/spl", res["spl"], step=self.iteration)
        reporter.metric("val/time_s", self.elapsed_s, step=self.iteration)
        return res


def adapt(config: AdaptConfig, out_dir: Path | str, reporter: Reporter | None = None,
          expert: torch.nn.Module | None = None) -> AdaptResult:
    """Train (or resume training) a refiner for `config.robot`; see the module docstring.

    `expert` (optional) is an in-memory frozen guide used instead of loading
    `config.expert` (which then only labels the run); it is not copied into the run folder.

    Raises ConfigError for bad budgets, unknown variants, wrong expert kinds and a resume
    folder of another robot/variant (nothing is overwritten then); raises
    `cenav.reporting.Cancelled` after checkpointing when `reporter.should_stop()`.
    """
    reporter = reporter or NullReporter()
    if expert is not None and not config.expert:
        config = dataclasses.replace(config, expert="<in-memory>")
    variant = config.validate()
    out_dir = Path(out_dir)
    run = TrainingRun(config, variant, out_dir, expert=expert)
    resumed = run.resume()
    reporter.params({"robot": config.robot, "variant": config.variant, "seed": config.seed,
                     "num_envs": config.num_envs, "minutes": config.minutes,
                     "iterations": config.iterations, "validation_suite": config.validation_suite or "none",
                     "validation_every": config.validation_every})
    if resumed:  # a metric, not a param: a run resumed twice keeps one MLflow run (params are write-once)
        _log.info("resumed at iteration %d (%.1f s trained)", run.iteration, run.elapsed_s)
        reporter.metric("resumed_at", float(run.iteration), step=run.iteration)
    val_on = bool(config.validation_suite)
    from cenav.eval.suite import robot_radius_warning

    for name in dict.fromkeys(n for n in (config.validation_suite, config.final_suite) if n):
        if warning := robot_radius_warning(name, config.robot):
            _log.warning(warning)
    while not run.finished():
        metrics = run.train_iteration(reporter.should_stop)
        it = run.iteration
        for name, value in metrics.items():
            reporter.metric(name, value, step=it)
        reporter.metric("time/train_s", run.elapsed_s, step=it)
        if val_on and config.validation_every and it % config.validation_every == 0 and not run.finished():
            run.validate(reporter)
        if it % config.checkpoint_every == 0:
            run.save()
        reporter.progress(run.progress(), f"iteration {it} λ={metrics['lambda']:.3f} "
                          f"r={metrics['reward/total']:.2f}")
        if reporter.should_stop():
            run.save()
            raise Cancelled(f"adapt cancelled at iteration {it}")
    final: dict[str, float] = {}
    if val_on and (not run.history or run.history[-1]["iteration"] != run.iteration):
        final.update({f"val/{k}": v for k, v in run.validate(reporter).items()})
    elif run.history:
        final.update({"val/sr": run.history[-1]["sr"], "val/spl": run.history[-1]["spl"]})
    ckpt = run.save()
    reporter.artifact(ckpt, "checkpoint")
    t90 = time_to_fraction(run.history)
    final["ett_s"] = run.elapsed_s
    final["ett_h"] = run.elapsed_s / 3600.0
    if t90 is not None:
        final["time_to_90_s"] = t90
    if config.final_suite:
        from cenav.rl.validation import evaluate_final

        final.update(evaluate_final(run.policy(), config.robot, config.final_suite, reporter, config.device))
    for name, value in final.items():  # val/* was logged at this step by `validate` already
        if not name.startswith("val/"):
            reporter.metric(name, value, step=run.iteration)
    reporter.progress(1.0, f"done: {run.iteration} iterations, ETT {run.elapsed_s:.0f} s")
    return AdaptResult(ckpt, run.elapsed_s, t90, run.iteration, final, run.history)
