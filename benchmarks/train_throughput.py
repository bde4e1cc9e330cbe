"""Stage-2 training throughput, before and after a change, in one run (issue 12, item 3).

Runs `cenav-cli bench train --robot go2 --envs 1024 --json` alternately in two checkouts
(`--before`, e.g. a `git worktree` of the older commit, and `--after`, this one), each in a
fresh process that imports that checkout's `cenav`, `--runs` times each, and reports the
median env-steps/s of each with the per-run numbers. Run it on an idle machine:

    git worktree add --detach /tmp/before <old-commit>
    .venv/bin/python benchmarks/train_throughput.py --before /tmp/before --runs 3 \
        --out results/bench/train_throughput.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from timing import CLI_CODE, commit_of, json_tail, machine  # a sibling module


def _bench(tree: Path, args: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", CLI_CODE, "bench", "train", *args, "--json"], cwd=tree, env=env,
                         capture_output=True, text=True, check=True).stdout
    return json_tail(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, required=True, help="checkout of the code before the change")
    ap.add_argument("--after", type=Path, default=Path(__file__).resolve().parents[1], help="checkout after it")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--robot", default="go2")
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=0, help="torch threads per run (0: torch's default, all cores)")
    ap.add_argument("--iterations", type=int, default=0,
                    help="timed iterations per run (0: bench train's default, 3)")
    ap.add_argument("--out", type=Path, default=None, help="write the JSON report here")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    bench_args = ["--robot", a.robot, "--envs", str(a.envs)] + (["--threads", str(a.threads)] if a.threads else [])
    bench_args += ["--iterations", str(a.iterations)] if a.iterations else []
    trees = {"before": a.before.resolve(), "after": a.after.resolve()}
    runs: dict[str, list[dict]] = {k: [] for k in trees}
    for i in range(a.runs):  # alternate, so that a drift of the machine hits both alike
        for name, tree in trees.items():
            r = _bench(tree, bench_args)
            runs[name].append(r)
            print(f"run {i + 1} {name:<6} {r['env_steps_per_s']:8.0f} env-steps/s  "
                  f"(collect {r['collect_s_per_iter']:.2f} s + update {r['update_s_per_iter']:.2f} s)", flush=True)
    report = {
        "command": "cenav-cli bench train " + " ".join(bench_args),
        "machine": machine(),
        "load_average_at_end": os.getloadavg(),
    }
    for name, tree in trees.items():
        rs = runs[name]
        report[name] = {
            "commit": commit_of(tree),
            "median_env_steps_per_s": statistics.median(r["env_steps_per_s"] for r in rs),
            "median_collect_s": statistics.median(r["collect_s_per_iter"] for r in rs),
            "median_update_s": statistics.median(r["update_s_per_iter"] for r in rs),
            "runs": rs,
        }
    b, c = report["before"]["median_env_steps_per_s"], report["after"]["median_env_steps_per_s"]
    print(f"median: before {b:.0f} ({report['before']['commit']}), after {c:.0f} ({report['after']['commit']}): "
          f"{c / b:.2f}x")
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
