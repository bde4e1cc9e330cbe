"""Validation SR vs training wall-clock of stage-2 runs, from their checkpoints.

Usage:
    .venv/bin/python benchmarks/plot_curves.py runs/adapt/go2-cenav runs/adapt/go2-pure-rl \
        --out docs/sr_vs_wallclock.png [--dwa runs/eval/dwa-go2/report.json]

Each run folder holds checkpoints/last.pt, whose `history` lists the periodic validations
({"iteration", "time_s", "sr", "spl"}; time_s is training wall-clock, validation excluded).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from cenav.rl.checkpoint import load_checkpoint, resolve_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="adapt run folders")
    parser.add_argument("--out", type=Path, default=Path("docs/sr_vs_wallclock.png"))
    parser.add_argument("--dwa", type=Path, default=None, help="a DWA report.json to draw as a line")
    args = parser.parse_args()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for run in args.runs:
        payload = load_checkpoint(resolve_checkpoint(run))
        history = payload.get("history") or []
        minutes = [h["time_s"] / 60 for h in history]  # measured validations only
        sr = [h["sr"] for h in history]
        ax.plot(minutes, sr, marker="o", label=f"{payload['variant']} ({payload['robot']})")
    if args.dwa is not None:
        report = json.loads(args.dwa.read_text())
        ax.axhline(report["metrics"]["msr"], color="grey", ls="--", label="DWA mSR (paper suite)")
    ax.set_xlabel("stage-2 training wall-clock [min] (2-core CPU)")
    ax.set_ylabel("validation SR (quick suite)")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)


if __name__ == "__main__":
    main()
