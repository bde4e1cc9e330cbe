"""`cenav-cli` commands: pretrain, experts, expert modes|diagnose|ship, bench expert."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Annotated

import torch
import typer

from cenav import vocabulary as vocab
from cenav.cli.bench import bench_app
from cenav.cli.output import emit_json
from cenav.cli.progress import ProgressReporter
from cenav.errors import ConfigError
from cenav.models.checkpoint import build_expert, load_expert
from cenav.models.expert import EXPERT_KINDS

__all__ = ["register"]

expert_app = typer.Typer(help="Stage-1 expert tools.", no_args_is_help=True)

BENCH_TARGET_MS = 2.0  # issue 3: one VelFlow sample, batch 1, one thread


def pretrain_cmd(
    out: Annotated[Path, typer.Option("--out", help="Output folder (dataset/, checkpoints/, expert.pt).")],
    preset: Annotated[str, typer.Option(help=f"Dataset preset: {vocab.choices(vocab.PRESETS)}.")] = "quick",
    expert: Annotated[str | None, typer.Option(help=f"{vocab.choices(vocab.EXPERT_KINDS)} (default velflow, or the baseline's).")] = None,
    baseline: Annotated[
        str | None,
        typer.Option(help="Table 2 imitation baseline: bc (regression) | dp (diffusion), trained on the executed DWA command of each state."),
    ] = None,
    robot: Annotated[
        str,
        typer.Option(help="ideal (0.2 m disc) or a robot (go2, spot, ...): DWA tuned to it drives its plant to make the dataset."),
    ] = "ideal",
    seed: Annotated[int, typer.Option(help="Dataset and training seed.")] = 0,
    device: Annotated[str, typer.Option(help="torch device.")] = "cpu",
    steps: Annotated[int | None, typer.Option(help="Training steps (default: per preset).")] = None,
    batch_size: Annotated[int, typer.Option(help="Pairs per step.")] = 512,
    threads: Annotated[int | None, typer.Option(help="torch threads (default: all cores).")] = None,
    time_budget: Annotated[float | None, typer.Option(help="Stop training after this many seconds.")] = None,
    dataset: Annotated[Path | None, typer.Option(help="Dataset folder (default OUT/dataset); share one between experts.")] = None,
    dataset_pairs: Annotated[int | None, typer.Option(help="Generate until this many pairs (default: the preset's); a dataset holding more is used whole.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Generate (or reuse) the DWA expert dataset and train a stage-1 expert on it.

    Baselines of Table 2: `cenav-cli pretrain --baseline bc --robot go2 --preset quick
    --out runs/experts/bc-go2` trains behaviour cloning on Go2's own DWA trajectories; the
    folder is where `cenav-cli eval --policy bc --robot go2` looks for it.
    """
    from cenav.expert.pretrain import PretrainConfig, pretrain  # heavy: world + DWA
    from cenav.models.baselines import BASELINES

    if baseline is not None and baseline not in BASELINES:
        raise ConfigError(f"--baseline must be one of {list(BASELINES)}, got {baseline!r}")
    kind = expert or (BASELINES[baseline] if baseline else "velflow")
    config = PretrainConfig(
        preset=preset, expert=kind, seed=seed, device=device, steps=steps,
        batch_size=batch_size, num_threads=threads, time_budget_s=time_budget,
        dataset_dir=str(dataset) if dataset else None, robot=robot, baseline=baseline,
        dataset_pairs=dataset_pairs,
    )
    config.validate()
    label = f"{baseline}-{robot}" if baseline else kind
    with ProgressReporter(f"pretrain {label}", quiet=json_out) as rep:
        result = pretrain(config, out, rep)
    payload = {"checkpoint": str(result.checkpoint), "steps": result.steps, **result.metrics}
    if json_out:
        emit_json(payload)
        return
    for k, v in payload.items():
        typer.echo(f"{k:24s} {v}")


def modes_cmd(
    expert: Annotated[Path, typer.Option("--expert", help="VelFlow (or diffusion) checkpoint or pretrain folder.")],
    regression: Annotated[Path | None, typer.Option(help="Regression checkpoint to compare.")] = None,
    n: Annotated[int, typer.Option(help="Samples to draw.")] = 256,
    seed: Annotated[int, typer.Option(help="Sampling seed.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Sample the expert at a decision point (box 1.5 m ahead, goal behind it): two modes?"""
    from cenav.expert.modes import decision_point_modes

    model = load_expert(_checkpoint(expert))
    reg = load_expert(_checkpoint(regression), expect_kind="regression") if regression else None
    report = decision_point_modes(model, n=n, seed=seed, regression=reg)
    if json_out:
        emit_json(report.to_dict())
        return
    typer.echo(f"{model.kind} at the decision point, {n} samples ({report.rule})")
    for c in report.clusters:
        vx, vy, w = c.centre
        typer.echo(f"  {c.name:5s}  weight {c.weight:5.1%}  centre vx {vx:+.2f} vy {vy:+.2f} vyaw {w:+.2f}")
    typer.echo(f"  dip ratio {report.dip_ratio:.2f}  bimodal: {report.bimodal}")
    if report.regression is not None:
        vx, vy, w = report.regression
        typer.echo(f"  regression      vx {vx:+.2f} vy {vy:+.2f} vyaw {w:+.2f}  between: {report.regression_between}")


def _checkpoint(path: Path) -> Path:
    return path / "expert.pt" if path.is_dir() else path


def _time_sample(model: torch.nn.Module, repeats: int) -> float:
    """Median wall time [ms] of one `sample(scan, state, n=1)` for a batch of 1."""
    scan, state = torch.rand(1, 144) * 4.0, torch.randn(1, 7)
    times = []
    with torch.inference_mode():
        for _ in range(max(5, repeats // 10)):
            model.sample(scan, state, n=1)
        for _ in range(repeats):
            t = time.perf_counter()
            model.sample(scan, state, n=1)
            times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def bench_expert_cmd(
    repeats: Annotated[int, typer.Option(help="Timed calls per expert.")] = 300,
    expert: Annotated[Path | None, typer.Option(help="Time this VelFlow checkpoint instead of a fresh one.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
) -> None:
    """One expert sample for a batch of 1 (encoder + flow) on ONE thread; target <= 2 ms."""
    if repeats < 1:
        raise ConfigError("--repeats must be >= 1")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        models = {k: build_expert(k).eval() for k in EXPERT_KINDS}
        if expert is not None:
            models["velflow"] = load_expert(_checkpoint(expert), expect_kind="velflow")
        ms = {k: _time_sample(m, repeats) for k, m in models.items()}
    finally:
        torch.set_num_threads(threads)
    params = {k: sum(p.numel() for p in m.parameters()) for k, m in models.items()}
    payload = {
        "threads": 1,
        "batch": 1,
        "target_ms": BENCH_TARGET_MS,
        "velflow_ms": ms["velflow"],
        "regression_ms": ms["regression"],
        "diffusion_ms": ms["diffusion"],
        "diffusion_steps": models["diffusion"].params.sample_steps,
        "diffusion_over_velflow": ms["diffusion"] / ms["velflow"],
        "params": params,
        "meets_target": ms["velflow"] <= BENCH_TARGET_MS,
    }
    if json_out:
        emit_json(payload)
        return
    typer.echo("one sample, batch 1, 1 thread (median)")
    for k in EXPERT_KINDS:
        typer.echo(f"  {k:10s} {ms[k]:7.3f} ms   {params[k] / 1e6:.2f} M params")
    typer.echo(
        f"  diffusion ({payload['diffusion_steps']} DDIM steps) / velflow = "
        f"{payload['diffusion_over_velflow']:.1f}x; target velflow <= {BENCH_TARGET_MS} ms: "
        f"{'met' if payload['meets_target'] else 'NOT met'}"
    )


def experts_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """The shipped General Experts (checksum checked) and the trained experts the GE-only
    policy names find ($CENAV_EXPERTS/<kind>.pt)."""
    from rich.console import Console
    from rich.table import Table

    from cenav.models.policy import default_expert_path
    from cenav.models.shipped import file_sha256, shipped_experts

    rows = []
    for e in shipped_experts():  # a handful
        ok = e.path.is_file() and file_sha256(e.path) == e.sha256
        rows.append({
            "name": e.name, "source": "shipped", "kind": e.kind, "path": str(e.path),
            "checksum_ok": ok, "heldout_loss": e.info.get("heldout_loss"),
            "loss": e.info.get("loss_name"), "dataset_pairs": e.info.get("dataset", {}).get("pairs"),
            "train_steps": e.info.get("train_steps"),
        })
    for kind in EXPERT_KINDS:
        path = default_expert_path(kind)
        if path.is_file():
            rows.append({"name": kind, "source": "trained", "kind": kind, "path": str(path),
                         "checksum_ok": None, "heldout_loss": None, "loss": None,
                         "dataset_pairs": None, "train_steps": None})
    if json_out:
        emit_json(rows)
        return
    table = Table(title="Experts")
    for col in ("name", "source", "kind", "held-out loss", "pairs", "steps", "checksum", "path"):
        table.add_column(col)
    for r in rows:
        loss = "" if r["heldout_loss"] is None else f"{r['loss']} {r['heldout_loss']:.3f}"
        ok = "" if r["checksum_ok"] is None else ("ok" if r["checksum_ok"] else "MISMATCH")
        table.add_row(r["name"], r["source"], r["kind"], loss, str(r["dataset_pairs"] or ""),
                      str(r["train_steps"] or ""), ok, r["path"])
    Console().print(table)
    if not rows:
        typer.echo("no experts: none shipped and none trained at $CENAV_EXPERTS", err=True)


def register(app: typer.Typer) -> None:
    """Add `pretrain`, `experts`, `expert modes` and `bench expert` to `app`."""
    app.command("pretrain")(pretrain_cmd)
    app.command("experts")(experts_cmd)
    expert_app.command("modes")(modes_cmd)
    app.add_typer(expert_app, name="expert")
    bench_app.command("expert")(bench_expert_cmd)
