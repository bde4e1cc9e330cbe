"""`cenav-cli` commands: adapt (stage 2), bench train, bench policy."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer

from cenav import vocabulary as vocab
from cenav.cli.bench import bench_app
from cenav.cli.checks import check_device, check_seed
from cenav.cli.output import emit_json
from cenav.errors import ConfigError
from cenav.rl.ppo_config import PPOConfig

__all__ = ["ValidationEveryOpt", "ValidationSuiteOpt", "register"]

# the validation curve's options, shared by `adapt` and `submit adapt`
ValidationSuiteOpt = Annotated[str, typer.Option(help="periodic validation suite: a built-in name ('' = none; "
                                                     "the local adapt also takes a suite .json)")]
ValidationEveryOpt = Annotated[int, typer.Option(help="validate every N iterations (0 = only at the end)")]


def _set_threads(threads: int) -> None:
    if threads < 0:
        raise ConfigError(f"--threads must be >= 0, got {threads}")
    if threads:
        import torch

        torch.set_num_threads(threads)


def _shipped_default(variant: str) -> str | None:
    """The shipped General Expert a guided `variant` uses when no --expert is given (its
    kind's `ge-<kind>`, as the service's planner picks it); None for pure RL, an unknown
    variant (refused by the config's validation) or a kind nothing is shipped of."""
    from cenav.models.shipped import find_shipped
    from cenav.rl.variants import get_variant

    try:
        kind = get_variant(variant).expert_kind
    except ConfigError:
        return None
    entry = find_shipped(f"ge-{kind}") if kind is not None else None  # by name: ge-velflow, not ge-velflow-dagger
    return entry.name if entry is not None else None


def _adapt(
    robot: Annotated[str, typer.Option(help="robot profile name or profile file")] = "go2",
    expert: Annotated[str | None, typer.Option(help="stage-1 expert: a shipped name or a checkpoint (guided "
                                                    "variants; default the variant's shipped ge-<kind>, as "
                                                    "`submit adapt`)")] = None,
    variant: Annotated[str, typer.Option(help=vocab.choices(vocab.VARIANTS))] = "cenav",
    minutes: Annotated[float, typer.Option(help="training budget in minutes of training wall-clock "
                                                "(or --iterations)")] = 0.0,
    iterations: Annotated[int, typer.Option(help="training budget in PPO iterations (or --minutes)")] = 0,
    out: Annotated[Path, typer.Option(help="run folder; an existing run there is resumed")] = Path("runs/adapt"),
    envs: Annotated[int, typer.Option("--envs", "--num-envs", help="parallel environments")] = 1024,
    steps: Annotated[int, typer.Option(help="rollout steps per env per iteration")] = 24,
    seed: Annotated[int, typer.Option(help="seed of worlds, starts, policy init and sampling")] = 0,
    device: Annotated[str, typer.Option(help="torch device")] = "cpu",
    validation_suite: ValidationSuiteOpt = "quick",
    validation_every: ValidationEveryOpt = 50,
    final_suite: Annotated[str, typer.Option(help="final evaluation suite ('' = none)")] = "",
    epochs: Annotated[int, typer.Option(help="PPO epochs per iteration")] = PPOConfig().num_epochs,
    threads: Annotated[int, typer.Option(help="torch CPU threads (0 = torch default)")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="print the result as JSON")] = False,
) -> None:
    """Adapt a refiner to ROBOT with guided PPO (stage 2); resumable from --out."""
    check_seed(seed)
    check_device(device)
    _set_threads(threads)
    from cenav.cli.progress import ProgressReporter
    from cenav.rl.adapt import AdaptConfig, adapt

    config = AdaptConfig(
        robot=robot, variant=variant, expert=expert or _shipped_default(variant), minutes=minutes,
        iterations=iterations, num_envs=envs, steps_per_iteration=steps, seed=seed, device=device,
        validation_suite=validation_suite, validation_every=validation_every, final_suite=final_suite,
        ppo=PPOConfig(num_epochs=epochs),
    )
    config.validate()
    from cenav.embodiments.profiles import robot_label

    with ProgressReporter(f"adapt {robot_label(robot)}/{variant}", quiet=json_out) as rep:
        result = adapt(config, out, rep)
    payload = {"checkpoint": str(result.checkpoint), "ett_s": result.ett_s,
               "time_to_90_s": result.time_to_90_s, "iterations": result.iterations,
               "metrics": result.metrics}
    if json_out:
        emit_json(payload)
    else:
        typer.echo(f"checkpoint {result.checkpoint}  iterations {result.iterations}  ETT {result.ett_s:.0f} s")
        for k, v in sorted(result.metrics.items()):
            typer.echo(f"  {k:<24} {v:.4f}")


def _bench_train(
    robot: Annotated[str, typer.Option()] = "go2",
    envs: Annotated[int, typer.Option()] = 1024,
    iterations: Annotated[int, typer.Option(help="timed iterations (after one warm-up)")] = 3,
    steps: Annotated[int, typer.Option(help="rollout steps per env per iteration")] = 24,
    variant: Annotated[str, typer.Option()] = "cenav",
    expert: Annotated[str | None, typer.Option(
        help="expert checkpoint (default: an untrained expert of the variant's kind, same cost)")] = None,
    epochs: Annotated[int, typer.Option(help="PPO epochs per iteration")] = PPOConfig().num_epochs,
    threads: Annotated[int, typer.Option(help="torch CPU threads (0 = torch default)")] = 0,
    json_out: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Training throughput in env-steps/s, incl. expert sampling and the PPO update."""
    if iterations < 1 or envs < 1 or steps < 1 or epochs < 1:
        raise ConfigError(f"--iterations, --envs, --steps and --epochs must be >= 1, got {iterations}, {envs}, "
                          f"{steps}, {epochs}")
    _set_threads(threads)
    from cenav.rl.adapt import AdaptConfig, TrainingRun
    from cenav.rl.variants import get_variant

    v = get_variant(variant)
    guide = None
    if v.uses_expert and expert is None:
        from cenav.models.checkpoint import build_expert

        guide = build_expert(v.expert_kind).eval()
        expert = "<in-memory>"  # the label `adapt` gives an in-memory guide: validate() loads no file
    config = AdaptConfig(robot=robot, variant=variant, expert=expert, iterations=iterations + 1,
                         num_envs=envs, steps_per_iteration=steps, validation_suite="",
                         ppo=PPOConfig(num_epochs=epochs))
    config.validate()
    with tempfile.TemporaryDirectory() as tmp:
        run = TrainingRun(config, v, Path(tmp), expert=guide)
        run.train_iteration()  # warm-up
        collect = update = 0.0
        t0 = time.perf_counter()
        for _ in range(iterations):
            m = run.train_iteration()
            collect += m["time/collect_s"]
            update += m["time/update_s"]
        total = time.perf_counter() - t0
    env_steps = envs * steps * iterations
    import torch

    payload = {"threads": torch.get_num_threads(), "epochs": epochs, "robot": robot, "variant": variant, "envs": envs, "steps": steps, "iterations": iterations,
               "env_steps_per_s": env_steps / total, "collect_s_per_iter": collect / iterations,
               "update_s_per_iter": update / iterations, "total_s": total}
    if json_out:
        emit_json(payload)
    else:
        typer.echo(f"train {robot}/{variant}: {payload['env_steps_per_s']:.0f} env-steps/s at {envs} envs "
                   f"(collect {payload['collect_s_per_iter']:.2f} s + update {payload['update_s_per_iter']:.2f} s "
                   f"per iteration of {steps} steps)")


def _bench_policy(
    policy: Annotated[Path | None, typer.Option(help="refiner checkpoint (default: untrained go2 stack)")] = None,
    robot: Annotated[str, typer.Option(help="robot of the untrained stack")] = "go2",
    threads: Annotated[int, typer.Option(help="torch CPU threads (>= 1)")] = 1,
    repeats: Annotated[int, typer.Option(help="timed steps (>= 1)")] = 200,
    export: Annotated[Path | None, typer.Option(help="also write the TorchScript module here")] = None,
    json_out: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Single-step latency of the deployed stack (expert sample -> refiner) at batch 1."""
    if threads < 1 or repeats < 1:
        raise ConfigError(f"--threads and --repeats must be >= 1, got {threads} and {repeats}")
    from cenav.rl.deploy import DeployedPolicy, export_policy, load_deployed, measure_latency

    if policy is not None:
        module = load_deployed(policy)
    else:
        from cenav.embodiments.profiles import get_profile
        from cenav.models.checkpoint import build_expert
        from cenav.rl.refiner import ActorCritic

        module = DeployedPolicy(ActorCritic(get_profile(robot).limits), build_expert("velflow"))
    eager = measure_latency(module, repeats=repeats, threads=threads)
    with tempfile.TemporaryDirectory() as tmp:
        path = export_policy(module, export or Path(tmp) / "policy.ts")
        import torch

        scripted = measure_latency(torch.jit.load(str(path)), repeats=repeats, threads=threads)
    payload = {"threads": threads, "eager_ms": eager, "torchscript_ms": scripted, "target_ms": 3.0}
    if json_out:
        emit_json(payload)
    else:
        typer.echo(f"policy latency (batch 1, {threads} thread): eager {eager['median_ms']:.2f} ms, "
                   f"TorchScript {scripted['median_ms']:.2f} ms median (p90 {scripted['p90_ms']:.2f}; target <= 3 ms)")


def register(app: typer.Typer) -> None:
    """Add `adapt` to `app` and `train`, `policy` to the `bench` group."""
    app.command("adapt")(_adapt)
    bench_app.command("train")(_bench_train)
    bench_app.command("policy")(_bench_policy)
