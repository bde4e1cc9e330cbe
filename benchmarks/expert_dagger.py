"""Does relabelling the expert's own states (DAgger) teach it what DWA's data lacks?
(docs/DESIGN.md §3 "Relabelled states"; issue 10's decision point.)

DWA, executing its own kept set, veers before it is close to an obstacle, so its data holds
almost no state where the right command is to brake and turn. GE-only VelFlow does reach
such states, and there it keeps its speed and collides. DAgger (Ross, Gordon, Bagnell,
AISTATS 2011) relabels the states that the learner visits with the expert's labels; here
the learner drives (`--driver`, the shipped VelFlow by default) and the labels are DWA's
kept sets at its states (`cenav.expert.generate.rollout_shard(driver=...)`).

Stages (each reads the previous one's files in OUT; results/expert_dagger/README.md has the
exact commands of the committed study):
    generate  OUT/dagger: the relabelled states (`--driver`, `--pairs`, `--seed`).
    train     fine-tunes `--init` (the shipped VelFlow by default) for `--steps` on each of
              `--variants`: dwa-only (DWA's data `--dwa-data`: the control, more training
              alone), dagger (half DWA's data, half relabelled), dagger-only (relabelled
              states; `--earlier` adds earlier rounds' datasets). Writes OUT/<variant>.pt.
    measure   for the shipped VelFlow, the variants in OUT and `--models NAME=CHECKPOINT`:
              held-out NLL on `--dwa-data` and on OUT/dagger (last shards), the commands at
              the relabelled data's brake states, and the decision points where DWA's kept
              set is bimodal (`benchmarks/decision_scan.py`); the brake shares of both data.

`--dwa-data` is a plain paper-preset dataset (`cenav-cli pretrain --preset paper
--dataset-pairs N --steps 1 --out runs/dwa-paper`). GE-only SR is measured with `cenav-cli
eval --policy OUT/<variant>.pt --robot ideal|go2 --suite paper --seed k --json`.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from cenav.expert.dataset import ShardArrays, ShardedDataset
from cenav.expert.generate import PRESETS, generate_dataset
from cenav.expert.pretrain import GE_VELOCITY_DROPOUT, drop_velocity
from cenav.models.checkpoint import load_expert, save_expert
from cenav.models.expert import ExpertBatch
from cenav.models.policy import ExpertPolicy
from cenav.models.precision import bf16_autocast
from cenav.models.shipped import file_sha256, load_expert_named, load_shipped
from cenav.vocabulary import WEIGHTINGS

# variant -> pairs per batch from (DWA's data, the relabelled states)
VARIANTS = {"dwa-only": (512, 0), "dagger": (256, 256), "dagger-only": (0, 512)}


def _mean_kept_vx(a: ShardArrays) -> np.ndarray:
    """(N,) mean vx [m/s] of each state's kept commands."""
    count = np.bincount(a.action_state, minlength=len(a.state))
    return np.bincount(a.action_state, weights=a.action[:, 0], minlength=len(a.state)) / np.maximum(count, 1)


def _braking(a: ShardArrays) -> np.ndarray:
    """(N,) states where DWA brakes: mean kept vx more than 0.3 m/s below the current vx."""
    return _mean_kept_vx(a) - a.state[:, 3] < -0.3


def brake_share(ds: ShardedDataset, shard: int) -> dict[str, float]:
    """Share of a shard's states whose mean kept vx is > 0.3 m/s below the current vx (DWA
    brakes), overall and with an obstacle < 1 m within +-15 deg of the heading; the kept
    commands K_s per state, overall and at brake states, and the brake states' share of the
    pairs (what a pair-weighted epoch gives them; docs/DESIGN.md §3 "Per-state weighting")."""
    a = ds.shard(shard)
    n = len(a.state)
    brake = _braking(a)
    scan = np.asarray(a.scan, dtype=np.float32)
    front = np.concatenate([scan[:, -6:], scan[:, :7]], axis=1).min(axis=1)  # rays within +-15 deg
    near = front < 1.0
    kept = ds.kept_index(shard)[2]  # K_s
    return {"states": float(n), "brake": float(brake.mean()), "near_front_1m": float(near.mean()),
            "brake_when_near_front": float(brake[near].mean()) if near.any() else 0.0,
            "kept_mean": float(kept.mean()),
            "kept_mean_brake": float(kept[brake].mean()) if brake.any() else 0.0,
            "kept_median_brake": float(np.median(kept[brake])) if brake.any() else 0.0,
            "brake_share_of_pairs": float(kept[brake].sum() / max(kept.sum(), 1))}


def stage_generate(out: Path, pairs: int, seed: int, driver: str) -> dict[str, object]:
    """Relabelled states: `driver` (shipped name or checkpoint) drives (T = 1, one sample per
    step), DWA labels."""
    flow, path = load_expert_named(driver)
    policy = ExpertPolicy(flow, seed=seed)
    preset = replace(PRESETS["paper"], num_pairs=pairs)
    t0 = time.perf_counter()
    ds, stats = generate_dataset(preset, out / "dagger", seed=seed, driver=policy.act,
                                 driver_id=f"{driver}:{file_sha256(path)}")
    return {"driver": driver, "dataset_checksum": ds.checksum, "pairs": ds.num_pairs, "states": ds.num_states,
            "seconds": time.perf_counter() - t0,
            "episodes": stats.episodes, "successes": stats.successes,
            "driver_success_rate": stats.successes / max(stats.episodes, 1)}


def _batches(ds: ShardedDataset, shards: list[int], batch: int, seed: int,
             weighting: str = "pairs") -> Iterator[ExpertBatch]:
    """Endless shuffled batches of `shards`, a new permutation each epoch."""
    for epoch in itertools.count():
        yield from ds.batches(batch, seed=seed + epoch, shards=shards, weighting=weighting)


def _brake_batches(datasets: list[ShardedDataset], batch: int, seed: int) -> Iterator[ExpertBatch]:
    """Endless batches of the brake states (`_braking`) of every training shard (all but the
    last) of `datasets`, each with one of its kept commands drawn uniformly."""
    pools = []
    for ds in datasets:
        for i in range(len(ds.shards) - 1):
            pools.append((ds, i, np.nonzero(_braking(ds.shard(i)))[0]))
    sizes = np.array([len(p[2]) for p in pools], dtype=float)
    if sizes.sum() == 0:
        raise SystemExit("--brake: the relabelled training shards hold no brake state")
    rng = np.random.default_rng(seed)
    while True:
        owner = rng.choice(len(pools), size=batch, p=sizes / sizes.sum())
        parts = []
        for k in np.unique(owner):
            ds, i, rows = pools[k]
            states = rng.choice(rows, size=int((owner == k).sum()))
            parts.append(ds.pairs(i, ds.draw_kept([i], np.zeros(len(states), dtype=np.int64), states, rng)))
        yield ExpertBatch(*(torch.cat([getattr(p, f) for p in parts]) for f in ("scan", "state", "action")))


def stage_train(out: Path, dwa_data: Path, steps: int, lr: float, seed: int, variants: list[str],
                init: str, earlier: list[Path], weighting: str = "pairs", lr_final: float = 1.0,
                tag: str = "", brake: int = 0) -> dict[str, object]:
    """Fine-tune `init` for `steps` on each variant's mixture (batch 512). The relabelled
    share is split evenly between this round's states and `earlier` rounds' (DAgger
    aggregates every round). `weighting`: what an epoch visits once ("pairs" | "states",
    `ShardedDataset.batches`). The learning rate decays by a cosine from `lr` to
    `lr * lr_final` (1: constant). `brake` of the relabelled pairs of a batch are brake
    states (`_brake_batches`): a diagnostic of whether their share is what limits the fit."""
    dwa = ShardedDataset(dwa_data)
    rounds = [ShardedDataset(out / "dagger")] + [ShardedDataset(p) for p in earlier]
    report: dict[str, object] = {}
    for variant in variants:
        torch.manual_seed(seed)
        model = load_expert_named(init)[0].train()
        opt = torch.optim.Adam(model.parameters(), lr=lr)
        n_dwa, n_dag = VARIANTS[variant]
        sources = [(dwa, n_dwa)] + [(r, (n_dag - brake) // len(rounds)) for r in rounds]
        streams = [
            _batches(data, list(range(len(data.shards) - 1)), size, seed + k, weighting)
            for k, (data, size) in enumerate(sources) if size > 0
        ] + ([_brake_batches(rounds, brake, seed)] if brake else [])
        t0 = time.perf_counter()
        for step in range(steps):
            for group in opt.param_groups:  # lr_t = lr (f + (1 - f) (1 + cos(pi t / T)) / 2)
                group["lr"] = lr * (lr_final + (1 - lr_final) * 0.5 * (1 + np.cos(np.pi * step / steps)))
            parts = [next(s) for s in streams]
            batch = parts[0] if len(parts) == 1 else type(parts[0])(
                *(torch.cat([getattr(p, f) for p in parts]) for f in ("scan", "state", "action")))
            batch = drop_velocity(batch, GE_VELOCITY_DROPOUT, seed, step)
            with bf16_autocast(True, "cpu"):  # bf16 where the CPU has it, as the shipped training
                loss = model.loss(batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step % 250 == 0:
                print(f"{variant} step {step} loss {loss.item():.3f}", flush=True)
        save_expert(out / f"{variant}{tag}.pt", model.eval(), extra={"finetuned_from": init, "steps": steps, "lr": lr,
                                                                "lr_final": lr_final, "weighting": weighting,
                                                                "brake_pairs_per_batch": brake})
        report[variant + tag] = {"steps": steps, "lr": lr, "lr_final": lr_final, "weighting": weighting,
                                 "brake_pairs_per_batch": brake,
                           "seconds": time.perf_counter() - t0}
    return report


@torch.no_grad()
def heldout_nll(model: torch.nn.Module, ds: ShardedDataset, batches: int = 32) -> dict[str, float]:
    """NLL (eq:nll, `VelFlow.nll`) of `batches` fixed held-out batches of 512
    pairs (the last shard), velocity given: the mean, which a few pairs far outside the
    flow's support dominate (a single pair's NLL reaches 10^3), and the median and the 99th
    percentile beside it."""
    nll = []
    torch.manual_seed(1234)
    for i, b in enumerate(ds.batches(512, seed=999, shards=[len(ds.shards) - 1])):
        if i >= batches:
            break
        nll.append(model.nll(b).float())
    x = torch.cat(nll)
    return {"mean": float(x.mean()), "median": float(x.median()), "q99": float(torch.quantile(x, 0.99))}


@torch.no_grad()
def brake_states(model: torch.nn.Module, ds: ShardedDataset, n: int = 400) -> dict[str, float]:
    """At `n` held-out states (last shard) where DWA brakes (mean kept vx > 0.3 m/s below
    the current vx): the current vx, the labels' mean vx and the model's (32 samples each)."""
    a = ds.shard(len(ds.shards) - 1)
    mean_vx = _mean_kept_vx(a)
    rows = np.nonzero(_braking(a))[0]
    pick = np.sort(np.random.default_rng(0).choice(rows, size=min(n, len(rows)), replace=False))
    scan = torch.as_tensor(np.asarray(a.scan[pick], dtype=np.float32))
    state = torch.as_tensor(a.state[pick])
    torch.manual_seed(0)
    x = model.sample(scan, state, n=32).float()
    return {"states": float(len(pick)), "current_vx": float(state[:, 3].mean()), "label_vx": float(mean_vx[pick].mean()),
            "model_vx": float(x[..., 0].mean())}


def stage_measure(out: Path, dwa_data: Path, extra: dict[str, Path]) -> dict[str, object]:
    """Data shares, held-out NLL on both datasets, the relabelled brake states and the
    decision points where DWA's kept set is bimodal (`decision_scan.scan`), per model: the
    shipped VelFlow, each variant trained in OUT, and `extra` (name -> checkpoint)."""
    from decision_scan import scan as decision_scan  # benchmarks/decision_scan.py, beside this file

    dwa = ShardedDataset(dwa_data)
    dag = ShardedDataset(out / "dagger")
    paths = {v: out / f"{v}.pt" for v in VARIANTS if (out / f"{v}.pt").is_file()} | extra
    models = {"shipped": load_shipped("ge-velflow")} | {k: load_expert(p).float().eval() for k, p in paths.items()}
    report: dict[str, object] = {
        "data": {"dwa": brake_share(dwa, 0), "dagger": brake_share(dag, 0)},
        "files": {k: str(p) for k, p in paths.items()},
        "models": {},
    }
    for name, m in models.items():
        rows = [r for r in decision_scan(m)["rows"] if r["bimodal"]]
        scenes = [{"width_m": r["obstacle_width_m"], "distance_m": r["obstacle_distance_m"], "speed_mps": r["speed_mps"],
                   "goal_m": r["goal_distance_m"], "kept": r["kept"], "kept_dip": r["dip_ratio"], "kept_vx": r["kept_vx"],
                   "left": r["expert"]["left"], "dip": r["expert"]["dip_ratio"], "bimodal": r["expert"]["bimodal"],
                   "vx": r["expert"]["vx"]} for r in rows]
        nll = {"dwa": heldout_nll(m, dwa), "dagger": heldout_nll(m, dag)}
        report["models"][name] = {
            "nll_dwa_heldout": nll["dwa"]["mean"], "nll_dagger_heldout": nll["dagger"]["mean"],
            "nll_dwa_heldout_median": nll["dwa"]["median"], "nll_dagger_heldout_median": nll["dagger"]["median"],
            "nll_dwa_heldout_q99": nll["dwa"]["q99"], "nll_dagger_heldout_q99": nll["dagger"]["q99"],
            "brake_states": brake_states(m, dag),
            "bimodal_scenes": sum(r["bimodal"] for r in scenes), "scenes": scenes,
        }
        print(name, {k: v for k, v in report["models"][name].items() if k != "scenes"})
        for r in scenes:
            print(f"   w {r['width_m']} d {r['distance_m']} v {r['speed_mps']} g {r['goal_m']}: kept vx {r['kept_vx']:.2f} "
                  f"dip {r['kept_dip']:.2f} | model vx {r['vx']:.2f} left {r['left']:.2f} dip {r['dip']:.2f}")
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stage", choices=("generate", "train", "measure"), required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--dwa-data", type=Path, required=True)
    parser.add_argument("--pairs", type=int, default=1_000_000)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--variants", default="dwa-only,dagger", help=f"comma-separated, of {sorted(VARIANTS)}")
    parser.add_argument("--driver", default="ge-velflow", help="generate: the expert that drives (shipped name or checkpoint)")
    parser.add_argument("--init", default="ge-velflow", help="train: the expert fine-tuned (shipped name or checkpoint)")
    parser.add_argument("--earlier", type=Path, nargs="*", default=[], help="train: relabelled datasets of earlier rounds")
    parser.add_argument("--models", nargs="*", default=[], help="measure: more experts, NAME=CHECKPOINT")
    parser.add_argument("--weighting", default="pairs", choices=WEIGHTINGS,
                        help="train: what an epoch visits once, each kept pair or each state")
    parser.add_argument("--lr-final", type=float, default=1.0, help="train: final lr fraction of a cosine (1: constant)")
    parser.add_argument("--brake", type=int, default=0, help="train: pairs per batch drawn from brake states")
    parser.add_argument("--tag", default="", help="train: suffix of the written OUT/<variant><tag>.pt")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", type=Path, help="write the stage's report here")
    args = parser.parse_args()
    variants = args.variants.split(",")
    if unknown := sorted(set(variants) - set(VARIANTS)):
        parser.error(f"--variants: unknown {unknown}, known {sorted(VARIANTS)}")
    if not 0.0 < args.lr_final <= 1.0:
        parser.error(f"--lr-final must lie in (0, 1] (1: constant), got {args.lr_final}")
    if args.threads < 1:
        parser.error(f"--threads must be >= 1, got {args.threads}")
    if args.brake and not all(VARIANTS[v][1] for v in variants):
        parser.error(f"--brake draws from the relabelled states: {[v for v in variants if not VARIANTS[v][1]]} use none")
    if args.brake and not all(0 < args.brake <= VARIANTS[v][1] for v in variants):
        parser.error(f"--brake N takes N of a variant's relabelled pairs per batch: 0 < N <= "
                     f"{min(VARIANTS[v][1] for v in variants)} for {variants}")
    torch.set_num_threads(args.threads)
    if args.stage == "generate":
        report = stage_generate(args.out, args.pairs, args.seed, args.driver)
    elif args.stage == "train":
        report = stage_train(args.out, args.dwa_data, args.steps, args.lr, args.seed, variants,
                             args.init, args.earlier, args.weighting, args.lr_final, args.tag, args.brake)
    else:
        report = stage_measure(args.out, args.dwa_data, dict((k, Path(v)) for k, v in (m.split("=", 1) for m in args.models)))
    print(json.dumps({k: v for k, v in report.items() if k != "models"}, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
