"""The state encoder's CNN, channels-first against channels-last, in one process (docs/DESIGN.md §5).

For each circular convolution of a `StateEncoder` (its real shapes) and for the whole
encoder, times the channels-first evaluation (`CircularConv1d.direct`; the encoder with
`channels_last=False`) against the channels-last one (`CircularConv1d.channels_last`;
`channels_last=True`): forward without gradients at the collection batch (1,024 envs) and
forward + backward at one PPO minibatch (6,144 samples). `timing` is a sibling module
(the script's directory is on sys.path). The two alternate, `--repeats` times each,
and the medians are reported. Run it on an idle machine:

    .venv/bin/python benchmarks/encoder_layout.py --threads 2 --out results/bench/encoder_layout.json

`--bf16` runs every evaluation under bf16 autocast (the training precision on a CPU with
native bf16) and adds, for the whole encoder, every layer as an unfolded (im2col) GEMM
(`CircularConv1d.unfolded`, which the encoder used for its one-channel layer until 08810cc). Run
from a checkout before 700c635 (`PYTHONPATH=<worktree of 4ae129a>`), the whole encoder's
channels-first case on a CPU with AMX is the circulant GEMM that commit removed.

From 08810cc the whole encoder's channels-last case also writes each SiLU into the next
layer's padded input and reads the features with the MLP's reordered scan columns (no
flatten, no concatenation; `StateEncoder._mlp_channels_last`), and so does the unfolded
case; the channels-first case flattens (a view in that layout) and concatenates, as `cnn`
always did. The whole-encoder row therefore compares the encoder's two code paths, not the
convolution layout alone; the per-layer rows do that.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import torch
from timing import COLLECT_BATCH, MINIBATCH, median_ms, parse_args, write_report

from cenav.models.circular_conv import CircularConv1d
from cenav.models.encoder import StateEncoder, normalise_state
from cenav.sim.observation import NUM_RAYS, SCAN_RANGE, STATE_DIM


def _precision(bf16: bool) -> contextlib.AbstractContextManager:
    return torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()


def _all_unfolded(enc: StateEncoder, scan: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
    """The encoder with every convolution as `CircularConv1d.unfolded` (channels-last),
    read by the channels-last path's MLP where the checkout has it (08810cc on)."""
    h = (scan / SCAN_RANGE).unsqueeze(2)
    for conv, act in zip(enc.cnn[0::2], enc.cnn[1::2], strict=True):
        h = act(conv.unfolded(h))
    if hasattr(enc, "_mlp_channels_last"):
        return enc._mlp_channels_last(h, normalise_state(state))
    return enc.mlp(torch.cat([h.transpose(1, 2).flatten(1), normalise_state(state)], dim=1))


def _train_step(fn: Callable[[], torch.Tensor], bf16: bool) -> Callable[[], None]:
    def step() -> None:
        with _precision(bf16):
            out = fn()
        out.float().sum().backward()
    return step


def _no_grad(fn: Callable[[], torch.Tensor], bf16: bool) -> Callable[[], None]:
    def call() -> None:
        with torch.no_grad(), _precision(bf16):
            fn()
    return call


def _conv_cases(enc: StateEncoder, repeats: int, bf16: bool) -> list[dict]:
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
            ms = median_ms({"channels_first": wrap(first, bf16), "channels_last": wrap(last, bf16)}, repeats)
            row[f"{mode} at {batch} [ms]"] = ms
        rows.append(row)
        length = conv.out_length
    return rows


def _encoder_case(enc: StateEncoder, repeats: int, bf16: bool) -> dict:
    row: dict = {"layer": "whole encoder (CNN + MLP)"}
    for batch, mode in ((COLLECT_BATCH, "forward"), (MINIBATCH, "forward+backward")):
        scan, state = SCAN_RANGE * torch.rand(batch, NUM_RAYS), torch.randn(batch, STATE_DIM)

        def first(scan: torch.Tensor = scan, state: torch.Tensor = state) -> torch.Tensor:
            return enc(scan, state, channels_last=False)

        def last(scan: torch.Tensor = scan, state: torch.Tensor = state) -> torch.Tensor:
            return enc(scan, state, channels_last=True)

        def unfolded(scan: torch.Tensor = scan, state: torch.Tensor = state) -> torch.Tensor:
            return _all_unfolded(enc, scan, state)

        wrap = _no_grad if mode == "forward" else _train_step
        fns = {"channels_first": wrap(first, bf16), "channels_last": wrap(last, bf16)}
        if bf16 and hasattr(CircularConv1d, "unfolded"):  # not in a checkout before 700c635
            fns["unfolded"] = wrap(unfolded, bf16)
        row[f"{mode} at {batch} [ms]"] = median_ms(fns, repeats)
    return row


def main() -> None:
    a = parse_args(__doc__, repeats=15, bf16_flag=True)
    enc = StateEncoder()
    rows = [*_conv_cases(enc, a.repeats, a.bf16), _encoder_case(enc, a.repeats, a.bf16)]
    for row in rows:
        cells = "  ".join(f"{k.replace(' [ms]', '')}: " + " / ".join(f"{name} {ms:.1f}" for name, ms in v.items()) + " ms"
                          for k, v in row.items() if k != "layer")
        print(f"{row['layer']:<42} {cells}")
    write_report(a, "encoder_layout.py" + (" --bf16" if a.bf16 else ""), {"bf16": a.bf16, "rows": rows})


if __name__ == "__main__":
    main()
