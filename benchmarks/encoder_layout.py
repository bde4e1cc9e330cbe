"""The state encoder's CNN, channels-first against channels-last, in one process (docs/DESIGN.md §5).

For each circular convolution of a `StateEncoder` (its real shapes) and for the whole
encoder, times the channels-first evaluation (`CircularConv1d.direct`, the encoder's `cnn`
flattened) against the channels-last one (`CircularConv1d.channels_last`, the encoder's
`forward`): forward without gradients at the collection batch (1,024 envs) and forward +
backward at one PPO minibatch (6,144 samples). The two alternate, `--repeats` times each,
and the medians are reported. Run it on an idle machine:

    .venv/bin/python benchmarks/encoder_layout.py --threads 2 --out results/bench/encoder_layout.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import torch

from cenav.models.circular_conv import CircularConv1d
from cenav.models.encoder import StateEncoder, normalise_state
from cenav.models.precision import native_bf16
from cenav.results.provenance import cpu_model
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE, STATE_DIM

COLLECT_BATCH = 1024  # envs of `bench train`
MINIBATCH = 6144  # 1,024 envs x 24 steps / 4 minibatches (PPOConfig)


def _median_ms(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median wall-clock [ms] of each fn, called alternately after two warm-up calls each."""
    for fn in fns.values():
        fn()
        fn()
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(1e3 * (time.perf_counter() - t0))
    return {k: statistics.median(v) for k, v in times.items()}


def _train_step(fn: Callable[[], torch.Tensor]) -> Callable[[], None]:
    def step() -> None:
        fn().sum().backward()
    return step


def _no_grad(fn: Callable[[], torch.Tensor]) -> Callable[[], None]:
    def call() -> None:
        with torch.no_grad():
            fn()
    return call


def _conv_cases(enc: StateEncoder, repeats: int) -> list[dict]:
    rows, length = [], NUM_RAYS
    for conv in enc.cnn[0::2]:
        assert isinstance(conv, CircularConv1d)
        row: dict = {"layer": f"{conv.in_channels}->{conv.out_channels} channels, {length} -> {conv.out_length} rays"}
        for batch, mode in ((COLLECT_BATCH, "forward"), (MINIBATCH, "forward+backward")):
            x = torch.randn(batch, conv.in_channels, length, requires_grad=conv.in_channels > 1 and mode != "forward")
            x_cl = x.detach().transpose(1, 2).contiguous().requires_grad_(x.requires_grad)
            first = lambda x=x, conv=conv: conv.direct(x)  # noqa: E731
            last = lambda x_cl=x_cl, conv=conv: conv.channels_last(x_cl)  # noqa: E731
            wrap = _no_grad if mode == "forward" else _train_step
            ms = _median_ms({"channels_first": wrap(first), "channels_last": wrap(last)}, repeats)
            row[f"{mode} at {batch} [ms]"] = ms
        rows.append(row)
        length = conv.out_length
    return rows


def _encoder_case(enc: StateEncoder, repeats: int) -> dict:
    row: dict = {"layer": "whole encoder (CNN + MLP)"}
    for batch, mode in ((COLLECT_BATCH, "forward"), (MINIBATCH, "forward+backward")):
        scan, state = SCAN_RANGE * torch.rand(batch, NUM_RAYS), torch.randn(batch, STATE_DIM)

        def first(scan: torch.Tensor = scan, state: torch.Tensor = state) -> torch.Tensor:
            feat = enc.cnn((scan / SCAN_RANGE).unsqueeze(1)).flatten(1)
            return enc.mlp(torch.cat([feat, normalise_state(state)], dim=1))

        def last(scan: torch.Tensor = scan, state: torch.Tensor = state) -> torch.Tensor:
            return enc(scan, state)

        wrap = _no_grad if mode == "forward" else _train_step
        row[f"{mode} at {batch} [ms]"] = _median_ms({"channels_first": wrap(first), "channels_last": wrap(last)},
                                                    repeats)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--repeats", type=int, default=15, help="timed calls of each evaluation")
    ap.add_argument("--out", type=Path, default=None, help="write the JSON report here")
    a = ap.parse_args()
    if a.threads < 1 or a.repeats < 1:
        ap.error("--threads and --repeats must be >= 1")
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    enc = StateEncoder()
    rows = [*_conv_cases(enc, a.repeats), _encoder_case(enc, a.repeats)]
    for row in rows:
        cells = "  ".join(f"{k.replace(' [ms]', '')}: {v['channels_first']:.1f} -> {v['channels_last']:.1f} ms"
                          for k, v in row.items() if k != "layer")
        print(f"{row['layer']:<42} {cells}")
    report = {
        "command": f"benchmarks/encoder_layout.py --threads {a.threads} --repeats {a.repeats}",
        "machine": {"cpus": os.cpu_count(), "cpu": cpu_model(), "native_bf16": native_bf16(),
                    "torch": torch.__version__, "platform": platform.platform()},
        "threads": a.threads,
        "rows": rows,
        "load_average_at_end": os.getloadavg(),
    }
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
