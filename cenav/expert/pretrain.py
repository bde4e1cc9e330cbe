"""Stage-1 training: generate (or reuse) the expert dataset, train an expert on it (paper §3.3)."""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from cenav.errors import ConfigError
from cenav.expert.dataset import ShardedDataset
from cenav.expert.generate import GenerationStats, generate_dataset, get_preset
from cenav.models.checkpoint import build_expert, save_expert
from cenav.models.expert import EXPERT_KINDS, ExpertBatch
from cenav.reporting import Cancelled, NullReporter, Reporter

__all__ = ["LOSS_NAMES", "TRAIN_STEPS", "PretrainConfig", "PretrainResult", "pretrain"]

_log = logging.getLogger(__name__)

LOSS_NAMES = {"velflow": "nll", "regression": "mse", "diffusion": "denoise"}
# optimisation steps per preset when PretrainConfig.steps is None
TRAIN_STEPS = {"tiny": 30, "quick": 1500, "paper": 200_000}


@dataclass(frozen=True)
class PretrainConfig:
    """Stage-1 training job.

    Attributes:
        preset: dataset preset ("tiny" | "quick" | "paper", see `cenav.expert.generate`).
        expert: "velflow" | "regression" | "diffusion".
        lr: Adam learning rate (paper §3.3.2 / DESIGN.md §2: 5e-4), cosine-decayed to
            `lr * lr_final_fraction`.
        lr_final_fraction: final fraction of the learning rate.
        batch_size: state-action pairs per step.
        steps: optimisation steps (None: TRAIN_STEPS[preset]).
        seed: dataset and training seed.
        device: torch device.
        bf16: bf16 autocast of the networks on CPU (AMX; DESIGN.md §5); flow log-dets in fp32.
        num_threads: torch intra-op threads (None: all cores).
        checkpoint_every: steps between checkpoints (and validation).
        log_every: steps between train-loss metrics.
        val_batches: held-out batches per validation.
        grad_clip: max gradient norm.
        time_budget_s: stop training after this many seconds (None: no limit).
        dataset_dir: dataset folder (None: out_dir/dataset); lets several experts share one
            generated dataset.
    """

    preset: str = "quick"
    expert: str = "velflow"
    lr: float = 5e-4  # paper §3.3.2
    lr_final_fraction: float = 0.1
    batch_size: int = 512
    steps: int | None = None
    seed: int = 0
    device: str = "cpu"
    bf16: bool = True
    num_threads: int | None = None
    checkpoint_every: int = 250
    log_every: int = 25
    val_batches: int = 16
    grad_clip: float = 1.0
    time_budget_s: float | None = None
    dataset_dir: str | None = None

    @property
    def train_steps(self) -> int:
        """Steps to train: `steps`, or the preset's default."""
        return self.steps if self.steps is not None else TRAIN_STEPS.get(self.preset, 3000)

    @property
    def loss_name(self) -> str:
        """Metric name of the loss: nll | mse | denoise."""
        return LOSS_NAMES[self.expert]

    def validate(self) -> None:
        """ConfigError naming the bad field."""
        get_preset(self.preset)
        if self.expert not in EXPERT_KINDS:
            raise ConfigError(f"expert must be one of {list(EXPERT_KINDS)}, got {self.expert!r}")
        if self.lr <= 0 or self.batch_size < 1 or self.train_steps < 1:
            raise ConfigError("lr, batch_size and steps must be positive")


@dataclass(frozen=True)
class PretrainResult:
    """Outcome of `pretrain`.

    Attributes:
        checkpoint: out_dir/expert.pt; dataset: out_dir/dataset; metrics: final metrics
        (val/<loss>, train/<loss>, dataset pairs, pairs/s, seconds ...); steps: steps done.
    """

    checkpoint: Path
    dataset: Path
    metrics: dict[str, float]
    steps: int


class _Scaled:
    """Maps a sub-task's progress [0, 1] onto [lo, hi] of the parent reporter."""

    def __init__(self, parent: Reporter, lo: float, hi: float) -> None:
        self.parent, self.lo, self.hi = parent, lo, hi

    def progress(self, fraction: float, message: str = "") -> None:
        self.parent.progress(self.lo + (self.hi - self.lo) * fraction, message)

    def metric(self, name: str, value: float, step: int | None = None) -> None:
        self.parent.metric(name, value, step)

    def params(self, values: dict[str, object]) -> None:
        self.parent.params(values)

    def artifact(self, path: Path, kind: str = "file") -> None:
        self.parent.artifact(path, kind)

    def should_stop(self) -> bool:
        return self.parent.should_stop()


def _split(ds: ShardedDataset, heldout: int) -> tuple[list[int], list[int]]:
    """(train shards, held-out shards); with one shard it serves both (logged)."""
    n = len(ds.shards)
    if n <= heldout:
        _log.warning("dataset has %d shard(s): validating on training data", n)
        return list(range(n)), list(range(n))
    return list(range(n - heldout)), list(range(n - heldout, n))


def _stream(ds: ShardedDataset, shards: list[int], batch: int, seed: int, epoch: int) -> Iterator[tuple[int, ExpertBatch]]:
    """Endless (epoch, batch) stream; each epoch reshuffles with seed (seed, epoch)."""
    while True:
        got = False
        for b in ds.batches(batch, seed=seed * 100_003 + epoch, shards=shards):
            got = True
            yield epoch, b
        if not got:  # fewer pairs than one batch: use what there is
            for b in ds.batches(batch, seed=seed * 100_003 + epoch, shards=shards, drop_last=False):
                yield epoch, b
        epoch += 1


def _autocast(config: PretrainConfig) -> contextlib.AbstractContextManager[None]:
    dev = torch.device(config.device).type
    if config.bf16:
        return torch.autocast(dev, dtype=torch.bfloat16)
    return contextlib.nullcontext()


@torch.no_grad()
def evaluate_loss(model: torch.nn.Module, ds: ShardedDataset, shards: list[int], config: PretrainConfig) -> float:
    """Mean loss over up to `val_batches` held-out batches, with a fixed noise seed (fp32)."""
    model.eval()
    total, count = 0.0, 0
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(1234)
        for i, b in enumerate(ds.batches(config.batch_size, seed=999, shards=shards, drop_last=False)):
            if i >= config.val_batches:
                break
            total += float(model.loss(b.to(config.device))) * len(b.action)
            count += len(b.action)
    model.train()
    return total / max(count, 1)


def _lr_at(config: PretrainConfig, step: int) -> float:
    """Cosine decay: lr * (f + (1 - f) * (1 + cos(pi * step / steps)) / 2)."""
    f = config.lr_final_fraction
    return config.lr * (f + (1 - f) * 0.5 * (1 + math.cos(math.pi * min(step / config.train_steps, 1.0))))


def pretrain(config: PretrainConfig, out_dir: Path | str, reporter: Reporter | None = None) -> PretrainResult:
    """Generate/reuse out_dir/dataset, train `config.expert` on it, write out_dir/expert.pt.

    Resumes from out_dir/checkpoints/last.pt (model, optimiser, step, RNG; a resumed run
    starts a fresh epoch). Metrics: train/<loss>, val/<loss> (held-out shards),
    dataset/pairs_per_s. Raises Cancelled after checkpointing when `reporter.should_stop()`.
    """
    config.validate()
    reporter = reporter or NullReporter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.num_threads or os.cpu_count() or 1)
    reporter.params({f"pretrain.{k}": v for k, v in asdict(config).items()})
    preset = get_preset(config.preset)

    data_dir = Path(config.dataset_dir) if config.dataset_dir else out_dir / "dataset"
    ds, gen_stats = generate_dataset(
        preset, data_dir, seed=config.seed, reporter=_Scaled(reporter, 0.0, 0.3)
    )
    train_shards, val_shards = _split(ds, preset.heldout_shards)

    torch.manual_seed(config.seed)
    model = build_expert(config.expert).to(config.device)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    ckpt_path = out_dir / "checkpoints" / "last.pt"
    step, epoch = _resume(ckpt_path, model, opt, config)
    name = config.loss_name
    stream = _stream(ds, train_shards, config.batch_size, config.seed, epoch)
    t0, running, n_run = time.perf_counter(), 0.0, 0
    train_loss = float("nan")
    model.train()
    while step < config.train_steps:
        epoch, batch = next(stream)
        for g in opt.param_groups:
            g["lr"] = _lr_at(config, step)
        with _autocast(config):
            loss = model.loss(batch.to(config.device))
        opt.zero_grad(set_to_none=True)
        loss.float().backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
        opt.step()
        step += 1
        running, n_run = running + float(loss.detach()), n_run + 1
        if step % config.log_every == 0 or step == config.train_steps:
            train_loss = running / n_run
            running, n_run = 0.0, 0
            reporter.metric(f"train/{name}", train_loss, step=step)
            reporter.progress(0.3 + 0.7 * step / config.train_steps, f"step {step}: {name} {train_loss:.3f}")
        over_time = config.time_budget_s is not None and time.perf_counter() - t0 > config.time_budget_s
        stop = reporter.should_stop()
        if step % config.checkpoint_every == 0 or stop or over_time:
            _save_checkpoint(ckpt_path, model, opt, step, epoch, config)
            reporter.metric(f"val/{name}", evaluate_loss(model, ds, val_shards, config), step=step)
        if stop:
            raise Cancelled(f"pretrain cancelled at step {step}")
        if over_time:
            _log.warning("time budget %.0f s reached at step %d", config.time_budget_s, step)
            break
    _save_checkpoint(ckpt_path, model, opt, step, epoch, config)
    val = evaluate_loss(model, ds, val_shards, config)
    reporter.metric(f"val/{name}", val, step=step)
    metrics = _final_metrics(name, val, train_loss, ds, gen_stats, step, time.perf_counter() - t0)
    expert_path = save_expert(out_dir / "expert.pt", model, {"config": asdict(config), "metrics": metrics})
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True))
    reporter.artifact(expert_path, "checkpoint")
    reporter.artifact(out_dir / "metrics.json", "metrics")
    reporter.progress(1.0, f"done: val/{name} {val:.3f}")
    return PretrainResult(expert_path, data_dir, metrics, step)


def _final_metrics(
    name: str, val: float, train: float, ds: ShardedDataset, gen: GenerationStats, steps: int, seconds: float
) -> dict[str, float]:
    return {
        f"val/{name}": val,
        f"train/{name}": train,
        "dataset/pairs": float(ds.num_pairs),
        "dataset/states": float(ds.num_states),
        "dataset/pairs_per_s": gen.pairs_per_second,
        "dataset/generation_s": gen.seconds,
        "train/steps": float(steps),
        "train/seconds": seconds,
    }


def _save_checkpoint(
    path: Path, model: torch.nn.Module, opt: torch.optim.Optimizer, step: int, epoch: int, config: PretrainConfig
) -> None:
    """Atomic training checkpoint: model, optimiser, step, epoch, RNG state, config."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(
        {
            "kind": model.kind,
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "step": step,
            "epoch": epoch,
            "rng": torch.get_rng_state(),
            "config": asdict(config),
        },
        tmp,
    )
    os.replace(tmp, path)


def _resume(path: Path, model: torch.nn.Module, opt: torch.optim.Optimizer, config: PretrainConfig) -> tuple[int, int]:
    """Load a training checkpoint if present; (step, next epoch). ConfigError on mismatch."""
    if not path.exists():
        return 0, 0
    try:
        ck = torch.load(path, map_location=config.device, weights_only=False)
    except Exception as exc:
        raise ConfigError(f"training checkpoint {path} is unreadable: {exc}") from exc
    if ck.get("kind") != config.expert:
        raise ConfigError(
            f"{path} is a {ck.get('kind')!r} training checkpoint; this run trains {config.expert!r} "
            "(use another --out)"
        )
    model.load_state_dict(ck["model"])
    opt.load_state_dict(ck["optimizer"])
    torch.set_rng_state(ck["rng"])
    _log.info("resuming %s training at step %d", config.expert, ck["step"])
    return int(ck["step"]), int(ck["epoch"]) + 1
