"""`cenav-cli bench ...`: speed benchmarks (sim, expert, train, policy).

Each module adds its own sub-command to `bench_app` (e.g. `cenav/cli/expert.py` adds
`bench expert`), so benchmarks live beside the code they measure.
"""

from __future__ import annotations

import typer

__all__ = ["bench_app", "register"]

bench_app = typer.Typer(help="Speed benchmarks; each prints a figure (use --json).", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    """Add the `bench` group to `app`."""
    app.add_typer(bench_app, name="bench")


@bench_app.command("sim")
def bench_sim(
    envs: int = typer.Option(1024, help="Parallel environments."),
    obstacles: int = typer.Option(500, help="Boxes per world (N_o)."),
    size: float = typer.Option(40.0, help="World side length l \\[m]."),
    steps: int = typer.Option(100, help="Timed steps."),
    warmup: int = typer.Option(20, help="Untimed warm-up steps before them (compilation)."),
    seed: int = typer.Option(0, help="World and command seed."),
    robot: str = typer.Option("go2", help="Plant: a built-in robot name, or 'ideal'."),
    threads: int = typer.Option(0, help="torch intra-op threads (0: torch default)."),
    engine: str = typer.Option("fast", help="'fast' (NavSim), or 'mujoco': each MuJoCo robot's "
                               "env-steps/s per core next to its fast plant's."),
    mujoco_envs: int = typer.Option(4, help="With --engine mujoco: MuJoCo envs (one MjData each)."),
    mujoco_steps: int = typer.Option(20, help="With --engine mujoco: timed MuJoCo steps."),
    json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Full NavSim step throughput (plant + kinematics + collision + scan + resets)."""
    import torch

    from cenav.cli.checks import check_seed
    from cenav.cli.output import emit_json
    from cenav.errors import ConfigError
    from cenav.sim.benchmark import SimBenchConfig, run_engine_benchmark, run_sim_benchmark

    check_seed(seed)
    if engine not in ("fast", "mujoco"):
        raise ConfigError(f"--engine must be 'fast' or 'mujoco', got {engine!r}")
    cfg = SimBenchConfig(envs=envs, obstacles=obstacles, size=size, steps=steps, warmup=warmup, seed=seed, robot=robot)
    if engine == "mujoco":
        rows = run_engine_benchmark(cfg, mujoco_envs=mujoco_envs, mujoco_steps=mujoco_steps)
        if json:
            emit_json({"engine": "mujoco", "rows": [r.__dict__ for r in rows]})
            return
        for r in rows:
            if not r.available:
                typer.echo(f"{r.robot:12s} {r.engine:7s} unavailable: {r.reason}")
                continue
            typer.echo(f"{r.robot:12s} {r.engine:7s} {r.env_steps_per_s_per_core:12,.1f} env-steps/s "
                       f"per core ({r.envs} envs, {r.step_ms:.1f} ms/step)")
        typer.echo(f"{obstacles} boxes, {size:g} m worlds; one torch thread; MuJoCo envs stepped "
                   "in a Python loop")
        return
    if threads < 0:
        from cenav.errors import ConfigError

        raise ConfigError(f"--threads must be >= 0, got {threads}")
    if threads:
        torch.set_num_threads(threads)
    res = run_sim_benchmark(cfg)
    if json:
        emit_json(res.to_dict())
        return
    typer.echo(
        f"sim: {res.env_steps_per_s:,.0f} env-steps/s full step ({res.step_ms:.1f} ms/step), "
        f"scan alone {res.scan_env_steps_per_s:,.0f} env-scans/s ({res.scan_ms:.1f} ms); "
        f"{envs} envs, {obstacles} boxes, {size:g} m, K={res.k}, K_s={res.k_sector}, plant={res.plant}, "
        f"compiled={res.compiled}, threads={res.threads}"
    )
    if res.note:
        typer.echo(f"note: {res.note}")
