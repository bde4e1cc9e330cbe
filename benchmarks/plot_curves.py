"""Validation SR vs training wall-clock of stage-2 runs, from results files or checkpoints.

Usage:
    .venv/bin/python benchmarks/plot_curves.py results/ablation/cenav-go2-*.json \
        results/ablation/pure-rl-go2-*.json --out docs/sr_vs_wallclock.png \
        [--dwa results/main/dwa-go2-seed0-*.json]

A results file (`cenav-cli results export`) holds the run's `curve`; a run folder holds
checkpoints/last.pt, whose `history` lists the same periodic validations ({"iteration",
"time_s", "sr", "spl"}; time_s is training wall-clock, validation excluded). Runs of one
method and budget share a colour; each seed is one line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from cenav.results.record import ResultRecord


def _curve(path: Path) -> tuple[str, str, list[tuple[float, float]]]:
    """(group, label, [(training wall-clock [s], validation SR)]) of a results file or an
    adapt run folder; a group is a method and its budget (one colour each)."""
    if path.suffix == ".json":
        record = ResultRecord.load(path)
        points = [(p.time_s, p.sr) for p in record.curve]
        budget = f", {record.config.minutes:g} min" if record.config.minutes else ""
        return f"{record.method}{budget}", f"{record.method} seed {record.config.seed}{budget}", points
    from cenav.rl.checkpoint import load_checkpoint, resolve_checkpoint

    payload = load_checkpoint(resolve_checkpoint(path))
    points = [(h["time_s"], h["sr"]) for h in payload.get("history") or []]
    return payload["variant"], f"{payload['variant']} ({payload['robot']})", points


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="results files (*.json) or adapt run folders")
    parser.add_argument("--out", type=Path, default=Path("docs/sr_vs_wallclock.png"))
    parser.add_argument("--dwa", type=Path, default=None, help="a DWA results file to draw as a line")
    args = parser.parse_args()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    colours: dict[str, str] = {}
    for run in args.runs:
        group, label, points = _curve(run)
        colour = colours.setdefault(group, f"C{len(colours)}")
        minutes = [t / 60 for t, _ in points]  # measured validations only
        ax.plot(minutes, [sr for _, sr in points], marker="o", ms=3, color=colour, alpha=0.8, label=label)
    if args.dwa is not None:
        ax.axhline(ResultRecord.load(args.dwa).msr, color="grey", ls="--", label="DWA mSR (paper suite)")
    ax.set_xlabel("stage-2 training wall-clock [min] (2-core CPU)")
    ax.set_ylabel("validation SR (quick suite)")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)


if __name__ == "__main__":
    main()
