"""Copycat probe: a short regression trained with its velocity input dropped (zeroed) for a
share p of the pairs, then (docs/DESIGN.md §3 "The copycat expert"):
- its error against the mean kept command of held-out states, next to copying the velocity;
- GE-only on the ideal agent, first `--pairs-per-level` pairs of each level of suite v2.

    .venv/bin/python benchmarks/copycat_probe.py --dataset runs/paper-kept/dataset --p 0.5 \
        --steps 2000 --out results/expert_factors/probe-p0.5.json

p = 1 zeroes the velocity of every training pair while evaluation still feeds the true one:
an out-of-distribution input, kept only as the end of the sweep.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from cenav.eval.runner import evaluate
from cenav.eval.suite import get_suite
from cenav.expert.dataset import ShardedDataset
from cenav.expert.pretrain import drop_velocity
from cenav.models.checkpoint import build_expert
from cenav.models.policy import ExpertPolicy


def kept_mean_errors(model: torch.nn.Module, ds: ShardedDataset, shard: int, states: int = 1000) -> dict:
    """|model mean - mean kept command| and |velocity - mean kept command| per axis, on
    `states` held-out states near (< 0.6 m) and far (> 1 m) from obstacles."""
    a = ds.shard(shard)
    rng = np.random.default_rng(0)
    nearest = np.asarray(a.scan, dtype=np.float32).min(1)
    order = np.argsort(a.action_state, kind="stable")
    acts, owner = a.action[order], a.action_state[order]
    out = {}
    for name, sel in (("near", nearest < 0.6), ("far", nearest > 1.0)):
        rows = rng.choice(np.where(sel)[0], min(states, int(sel.sum())), replace=False)
        scan = torch.from_numpy(np.asarray(a.scan[rows], dtype=np.float32))
        state = torch.from_numpy(np.asarray(a.state[rows]))
        with torch.no_grad():
            pred = model.sample(scan, state, n=1)[:, 0]
        kept = np.stack([acts[np.searchsorted(owner, r):np.searchsorted(owner, r, side="right")].mean(0) for r in rows])
        kept_t = torch.from_numpy(kept).float()
        out[name] = {"model": (pred - kept_t).abs().mean(0).tolist(),
                     "copy_velocity": (state[:, 3:6] - kept_t).abs().mean(0).tolist()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--p", type=float, required=True)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--pairs-per-level", type=int, default=50)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    ds = ShardedDataset(args.dataset)
    held_out = len(ds.shards) - 1
    model = build_expert("regression")
    opt = torch.optim.Adam(model.parameters(), lr=5e-4)
    stream = ds.batches(512, seed=0, shards=list(range(held_out)))
    t0 = time.perf_counter()
    model.train()
    for step in range(args.steps):  # PretrainConfig's schedule: cosine 5e-4 -> 5e-5, bf16, clip 1
        batch = drop_velocity(next(stream).to("cpu"), args.p, 0, step)  # p = 1: every pair (U[0, 1) < 1)
        for g in opt.param_groups:
            g["lr"] = 5e-4 * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * step / args.steps)))
        with torch.autocast("cpu", dtype=torch.bfloat16):
            loss = model.loss(batch)
        opt.zero_grad(set_to_none=True)
        loss.float().backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
    train_s = time.perf_counter() - t0
    model.eval()
    errors = kept_mean_errors(model, ds, held_out)
    suite = get_suite("paper").first_pairs(args.pairs_per_level)
    rep = evaluate(ExpertPolicy(model), "ideal", suite, keep_trajectories=False)
    data = {"p": args.p, "steps": args.steps, "train_seconds": train_s, "dataset": str(args.dataset),
            "dataset_params": {k: ds.params.get(k) for k in ("execute", "labels", "seed")},
            "kept_mean_error": errors, "ideal_sr": [lv.sr for lv in rep.levels], "ideal_msr": rep.metrics["msr"],
            "pairs_per_level": args.pairs_per_level}
    print(json.dumps({k: data[k] for k in ("p", "ideal_sr", "ideal_msr")}))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
