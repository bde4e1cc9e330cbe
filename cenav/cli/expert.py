"""`cenav-cli` commands: pretrain, experts, expert modes|diagnose|ship, bench expert."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from cenav import vocabulary as vocab
from cenav.cli.bench import bench_app
from cenav.cli.checks import check_device, check_seed
from cenav.cli.output import emit_json, table_console
from cenav.cli.progress import ProgressReporter
from cenav.errors import ConfigError
from cenav.vocabulary import EXPERT_KINDS

if TYPE_CHECKING:  # torch and the models load when a command runs, not with the CLI
    import torch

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
        typer.Option(help="ideal (0.2 m disc) or a robot (go2, spot, ...): DWA tuned to it drives its plant to make the dataset; --baseline needs a robot."),
    ] = "ideal",
    seed: Annotated[int, typer.Option(help="Dataset and training seed.")] = 0,
    device: Annotated[str, typer.Option(help="torch device.")] = "cpu",
    steps: Annotated[int | None, typer.Option(help="Training steps (default: per preset).")] = None,
    batch_size: Annotated[int, typer.Option(help="Pairs per step.")] = 512,
    threads: Annotated[int | None, typer.Option(help="torch threads (default: all cores).")] = None,
    time_budget: Annotated[float | None, typer.Option(help="Stop training after this many seconds.")] = None,
    dataset: Annotated[Path | None, typer.Option(help="Dataset folder (default OUT/dataset); share one between experts.")] = None,
    dataset_pairs: Annotated[int | None, typer.Option(help="Generate until this many pairs (default: the preset's); a dataset holding more is used whole.")] = None,
    patience: Annotated[
        int | None,
        typer.Option(help="Early stopping: stop after this many validations without a better held-out loss; the best-validated weights are kept."),
    ] = None,
    min_improvement: Annotated[
        float, typer.Option(help="With --patience: the held-out loss decrease that counts as better (loss units).")
    ] = 1e-3,
    checkpoint_every: Annotated[int, typer.Option(help="Steps between checkpoints and validations.")] = 250,
    val_batches: Annotated[int, typer.Option(help="Held-out batches per validation (fixed across validations).")] = 16,
    execute: Annotated[
        str | None,
        typer.Option(help="Command that drives the agent while recording: best (DWA's argmax) | kept (a kept candidate drawn uniformly per step). Default: kept, best for a baseline."),
    ] = None,
    velocity_dropout: Annotated[
        float | None,
        typer.Option(help="Share of training pairs whose velocity input is zeroed (against copying the velocity), in [0, 1). Default: 0.5, 0 for a baseline."),
    ] = None,
    lr: Annotated[float, typer.Option(help="Adam learning rate, cosine-decayed to --lr-final of it.")] = 5e-4,
    lr_final: Annotated[
        float, typer.Option("--lr-final", help="Final fraction of the learning rate, in (0, 1]; 1 keeps it constant.")
    ] = 0.1,
    weighting: Annotated[
        str,
        typer.Option(help=f"What an epoch visits once, {vocab.choices(vocab.WEIGHTINGS)}: every kept command (a state weighs by how many DWA kept), or every state with one kept command drawn."),
    ] = "pairs",
    driver: Annotated[
        str | None,
        typer.Option(help="DAgger's relabelling: this expert (shipped name or checkpoint) drives while recording, DWA labels the states it visits."),
    ] = None,
    init: Annotated[str | None, typer.Option(help="Start from this expert's weights (shipped name or checkpoint) instead of fresh ones.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Generate (or reuse) the DWA expert dataset and train a stage-1 expert on it.

    A DAgger round (docs/DESIGN.md §3 "Relabelled states"): `cenav-cli pretrain --preset paper
    --driver ge-velflow --init ge-velflow --lr 1e-4 --steps 6000 --out runs/dagger-1`.

    Baselines of Table 2: `cenav-cli pretrain --baseline bc --robot go2 --preset quick
    --out runs/experts/bc-go2` trains behaviour cloning on Go2's own DWA trajectories; the
    folder is where `cenav-cli eval --policy bc --robot go2` looks for it.
    """
    from cenav.expert.pretrain import PretrainConfig, pretrain  # heavy: world + DWA
    from cenav.models.baselines import BASELINES

    check_seed(seed)
    check_device(device)
    if baseline is not None and baseline not in BASELINES:
        raise ConfigError(f"--baseline must be one of {list(BASELINES)}, got {baseline!r}")
    kind = expert or (BASELINES[baseline] if baseline else "velflow")
    config = PretrainConfig(
        preset=preset, expert=kind, seed=seed, device=device, steps=steps,
        batch_size=batch_size, num_threads=threads, time_budget_s=time_budget,
        dataset_dir=str(dataset) if dataset else None, robot=robot, baseline=baseline,
        dataset_pairs=dataset_pairs, patience=patience, checkpoint_every=checkpoint_every,
        val_batches=val_batches, min_improvement=min_improvement, execute=execute,
        velocity_dropout=velocity_dropout, lr=lr, driver=driver, init=init,
        lr_final_fraction=lr_final, weighting=weighting,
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
    expert: Annotated[str, typer.Option("--expert", help="Shipped name (ge-velflow) or VelFlow/diffusion checkpoint or pretrain folder.")],
    regression: Annotated[str | None, typer.Option(help="Regression expert to compare: shipped name (ge-regression) or checkpoint.")] = None,
    n: Annotated[int, typer.Option(help="Samples to draw.")] = 256,
    seed: Annotated[int, typer.Option(help="Sampling seed.")] = 0,
    box_width: Annotated[float, typer.Option(help="Box side across the heading \\[m].")] = 1.0,
    box_distance: Annotated[float, typer.Option(help="Robot centre to the box's near face \\[m].")] = 1.5,
    speed: Annotated[float, typer.Option(help="Current forward speed vx \\[m/s], 0..1.5.")] = 1.0,
    goal: Annotated[float, typer.Option(help="Goal straight ahead at this distance \\[m].")] = 4.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Sample the expert at a decision point (a box ahead, the goal behind it): two modes?

    The default scene is a 1 m box 1.5 m ahead at 1 m/s. DWA's kept set has two modes only
    where it must brake and pass a narrow box, e.g. `--box-width 0.3 --box-distance 0.8`
    (docs/DESIGN.md §3 "Decision point"; `benchmarks/decision_scan.py` lists them)."""
    from cenav.expert.modes import DecisionPoint, decision_point_modes

    check_seed(seed)
    if n < 2:
        raise ConfigError(f"--n must be >= 2 samples (two clusters are looked for), got {n}")
    scene = DecisionPoint(obstacle_distance=box_distance, obstacle_width=box_width, goal_distance=goal, speed=speed)
    scene.validate()
    model = _load_any(str(expert))
    reg = _load_any(str(regression), "regression") if regression else None
    report = decision_point_modes(model, n=n, seed=seed, regression=reg, scene=scene)
    if json_out:
        emit_json(report.to_dict())
        return
    typer.echo(f"{model.kind} at the decision point (box {box_width:g} m wide, {box_distance:g} m ahead, "
               f"{speed:g} m/s, goal {goal:g} m), {n} samples ({report.rule})")
    for c in report.clusters:
        vx, vy, w = c.centre
        typer.echo(f"  {c.name:5s}  weight {c.weight:5.1%}  centre vx {vx:+.2f} vy {vy:+.2f} vyaw {w:+.2f}")
    typer.echo(f"  dip ratio {report.dip_ratio:.2f}  bimodal: {report.bimodal}")
    if report.data is not None:
        d = report.data
        typer.echo(f"  DWA's kept set here (the training targets): {d['kept']:.0f} commands, "
                   f"{d['left']:.0%} left, dip ratio {d['dip_ratio']:.2f}")
    if report.regression is not None:
        vx, vy, w = report.regression
        typer.echo(f"  regression      vx {vx:+.2f} vy {vy:+.2f} vyaw {w:+.2f}  between: {report.regression_between}")


def diagnose_cmd(
    expert: Annotated[str, typer.Option("--expert", help="Shipped name (ge-velflow) or checkpoint / pretrain folder.")],
    dataset: Annotated[Path, typer.Option(help="Expert dataset folder; its last shard is the held-out one.")],
    states: Annotated[int, typer.Option(help="Held-out states to measure.")] = 2000,
    samples: Annotated[int, typer.Option(help="Expert samples per state.")] = 16,
    temperatures: Annotated[str, typer.Option(help="VelFlow base-noise temperatures, comma-separated.")] = "1.0,0.5,0.0",
    near: Annotated[float, typer.Option(help="'Near an obstacle': nearest scan return closer than this \\[m].")] = 1.0,
    seed: Annotated[int, typer.Option(help="State selection and sampling seed.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Does the expert propose commands DWA would not keep near obstacles? Unsafe share (1 s
    constant-velocity rollout within 0.2 m of a scan return) of its samples and of DWA's kept
    set, near and far from obstacles, and held-out NLL (docs/DESIGN.md §3 "The expert")."""
    from cenav.expert.dataset import ShardedDataset
    from cenav.expert.diagnostics import expert_diagnostics

    check_seed(seed)
    try:
        temps = tuple(float(t) for t in temperatures.split(","))
    except ValueError as exc:
        raise ConfigError(f"--temperatures must be comma-separated numbers, got {temperatures!r}") from exc
    if states < 1 or samples < 1 or near <= 0 or any(t < 0 for t in temps):
        raise ConfigError("--states and --samples must be >= 1, --near > 0 and temperatures >= 0")
    model = _load_any(expert)
    ds = ShardedDataset(dataset, verify=False)
    held_out = [len(ds.shards) - 1]
    report = {"expert": expert, "kind": model.kind, "dataset": str(dataset), "shards": held_out,
              "samples": samples,
              **expert_diagnostics(model, ds, held_out, num_states=states, samples=samples,
                                   temperatures=temps, near=near, seed=seed)}
    if json_out:
        emit_json(report)
        return
    typer.echo(f"{model.kind} on {report['states']} held-out states; {report['near_share']:.1%} within "
               f"{near} m of an obstacle; DWA keeps {report['mean_kept_per_state']:.1f} commands per state")
    typer.echo("  unsafe share     near    far")
    k = report["kept_unsafe"]
    typer.echo(f"  DWA kept set    {k['near']:6.1%} {k['far']:6.1%}")
    for rule, v in report["samples_unsafe"].items():
        typer.echo(f"  expert {rule:8s} {v['near']:6.1%} {v['far']:6.1%}")
    if "nll" in report:
        typer.echo(f"  held-out NLL of the kept set: near {report['nll']['near']:.3f}, far {report['nll']['far']:.3f}")
    err = report["kept_mean_error"]
    typer.echo("  |command - mean kept command|, vx / vy / vyaw   near                 far")
    for label, key in (("expert mean", "expert"), ("current velocity", "copy_velocity")):
        near, far = (" / ".join(f"{x:.3f}" for x in err[key][w]) for w in ("near", "far"))
        typer.echo(f"  {label:17s} {near:>34s}   {far}")


def _load_any(name_or_path: str, kind: str | None = None) -> torch.nn.Module:
    """A shipped expert by name or a checkpoint / pretrain folder (`load_expert_named`)."""
    from cenav.models.shipped import load_expert_named

    return load_expert_named(name_or_path, kind)[0]


def _checkpoint(path: Path) -> Path:
    return path / "expert.pt" if path.is_dir() else path


def _time_sample(model: torch.nn.Module, repeats: int) -> float:
    """Median wall time [ms] of one `sample(scan, state, n=1)` for a batch of 1."""
    import torch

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
    import torch

    from cenav.models.checkpoint import build_expert, load_expert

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


def _short_path(path: str) -> str:
    """`path` relative to the working directory when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return path


def experts_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """The shipped General Experts (checksum checked) and the trained experts the GE-only
    policy names find ($CENAV_EXPERTS/<kind>.pt)."""
    from rich.table import Table

    from cenav.models.policy import default_expert_path
    from cenav.models.shipped import file_sha256, shipped_experts

    rows = []
    order = {k: i for i, k in enumerate(EXPERT_KINDS)}
    for e in sorted(shipped_experts(), key=lambda e: order.get(e.kind, len(order))):  # a handful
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
    for col in ("name", "source", "held-out loss", "pairs", "steps", "checksum"):
        table.add_column(col, no_wrap=True)
    for r in rows:
        loss = "" if r["heldout_loss"] is None else f"{r['loss']} {r['heldout_loss']:.3f}"
        ok = "" if r["checksum_ok"] is None else ("ok" if r["checksum_ok"] else "MISMATCH")
        pairs = f"{r['dataset_pairs'] / 1e6:.1f} M" if r["dataset_pairs"] else ""
        table.add_row(r["name"], r["source"], loss, pairs, str(r["train_steps"] or ""), ok)
    table_console().print(table)
    for r in rows:  # the files, below the table (a path would squeeze its columns)
        typer.echo(f"  {r['name']}: {_short_path(r['path'])}")
    if not rows:
        typer.echo("no experts: none shipped and none trained at $CENAV_EXPERTS", err=True)


def _git_commit() -> str:
    """HEAD's commit, with "+dirty" when the work tree has changes ("unknown" outside git)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def ship_cmd(
    run: Annotated[Path, typer.Argument(help="A pretrain output folder (expert.pt, metrics.json).")],
    name: Annotated[str, typer.Option(help="Shipped name, e.g. ge-velflow.")],
    dataset: Annotated[Path | None, typer.Option(help="Its dataset folder (default: the one it was trained on).")] = None,
    suite: Annotated[str, typer.Option(help="The benchmark suite of this release, recorded in the manifest.")] = "paper",
    to: Annotated[Path | None, typer.Option(help="Shipped-experts folder (default: the package's cenav/models/shipped).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the manifest entry as JSON.")] = False,
) -> None:
    """Ship a trained expert with the project (fp16 weights in cenav/models/shipped/ and a
    manifest entry: dataset checksum, suite version, held-out loss, steps, time, git commit)."""
    import json

    from cenav.eval.suite import get_suite
    from cenav.expert.dataset import ShardedDataset
    from cenav.models.checkpoint import load_expert_file
    from cenav.models.shipped import SHIPPED_DIR, ship_expert

    if not name.startswith("ge-") or not name[3:].replace("-", "").isalnum():
        raise ConfigError(f"--name must look like ge-<kind>, got {name!r}")
    ckpt, metrics_file = _checkpoint(run), run / "metrics.json"
    if not ckpt.is_file() or not metrics_file.is_file():
        raise ConfigError(f"{run} is not a finished pretrain folder (needs expert.pt and metrics.json)")
    extra = load_expert_file(ckpt).get("extra", {})
    metrics = json.loads(metrics_file.read_text())
    config = extra.get("config", {})
    data_dir = dataset or Path(config.get("dataset_dir") or run / "dataset")
    ds = ShardedDataset(data_dir, verify=False)
    loss = next(k for k in metrics if k.startswith("val/"))
    spec = get_suite(suite)
    info = {
        "dataset": {"preset": ds.params.get("preset", {}).get("name"), "checksum": ds.checksum,
                    "pairs": ds.num_pairs, "states": ds.num_states, "labels": ds.params.get("labels", "kept"),
                    "execute": ds.params.get("execute", "best"),
                    **({"driver": ds.params["driver"]} if "driver" in ds.params else {})},
        **({"init": extra["init"]} if extra.get("init") else {}),
        "velocity_dropout": extra.get("velocity_dropout", config.get("velocity_dropout") or 0.0),
        "lr": config.get("lr"),
        "lr_final_fraction": config.get("lr_final_fraction", 0.1),  # PretrainConfig's default
        "weighting": config.get("weighting", "pairs"),
        "suite": {"name": spec.name, "version": spec.version, "checksum": spec.checksum},
        "heldout_loss": metrics[loss],
        "loss_name": loss.removeprefix("val/"),
        "train_steps": int(metrics["train/steps"]),
        "best_step": int(metrics.get("train/best_step", metrics["train/steps"])),
        "train_seconds": metrics["train/seconds"],
        "batch_size": config.get("batch_size"),
        "threads": config.get("num_threads"),
        "git_commit": _git_commit(),
    }
    entry = ship_expert(ckpt, name, info, directory=to or SHIPPED_DIR)
    if json_out:
        emit_json({"name": entry.name, **entry.info})
        return
    size = entry.path.stat().st_size / 1e6
    typer.echo(f"shipped {entry.name} ({entry.kind}, {size:.1f} MB fp16) -> {entry.path}")
    typer.echo(f"  held-out {info['loss_name']} {info['heldout_loss']:.4f} after {info['train_steps']} steps, "
               f"dataset {ds.num_pairs:,} pairs ({ds.checksum[:12]}), suite {spec.name} v{spec.version}")


def register(app: typer.Typer) -> None:
    """Add `pretrain`, `experts`, `expert modes` and `bench expert` to `app`."""
    app.command("pretrain")(pretrain_cmd)
    app.command("experts")(experts_cmd)
    expert_app.command("modes")(modes_cmd)
    expert_app.command("ship")(ship_cmd)
    expert_app.command("diagnose")(diagnose_cmd)
    app.add_typer(expert_app, name="expert")
    bench_app.command("expert")(bench_expert_cmd)
