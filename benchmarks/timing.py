"""What the benchmark scripts share: arguments, alternating timing, the machine, the commit, the report.

`encoder_layout.py` and `update_compile.py` (in-process) and `train_throughput.py` and
`short_paths.py` (one process per checkout) import it; their directory is on sys.path when
run as scripts.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import torch

from cenav.models.precision import native_bf16
from cenav.results.provenance import cpu_model
from cenav.rl.adapt import AdaptConfig
from cenav.rl.ppo import PPOConfig

COLLECT_BATCH = 1024  # envs of `cenav-cli bench train`
MINIBATCH = COLLECT_BATCH * AdaptConfig.steps_per_iteration // PPOConfig.num_minibatches  # 6,144 samples


def parse_args(doc: str, repeats: int, bf16_flag: bool = False) -> argparse.Namespace:
    """--threads (default 2), --repeats, --out (and --bf16 with `bf16_flag`); sets torch's
    threads and seed 0."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    if bf16_flag:
        ap.add_argument("--bf16", action="store_true", help="run under bf16 autocast")
    ap.add_argument("--repeats", type=int, default=repeats, help="timed calls of each evaluation")
    ap.add_argument("--out", type=Path, default=None, help="write the JSON report here")
    a = ap.parse_args()
    if a.threads < 1 or a.repeats < 1:
        ap.error("--threads and --repeats must be >= 1")
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    return a


def median_ms(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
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


# `python -c CLI_CODE ARGS...` runs `cenav-cli ARGS...` of whichever checkout is first on PYTHONPATH.
CLI_CODE = "import sys; from cenav.cli.main import app; sys.argv = ['cenav-cli', *sys.argv[1:]]; app()"


def json_tail(out: str) -> dict:
    """The JSON object a `--json` command printed last on stdout (after any log lines)."""
    return json.loads(out[out.index("{"):])


def machine() -> dict[str, object]:
    """The machine a report was measured on: cores, CPU model, native bf16, torch, platform, Python."""
    return {"cpus": os.cpu_count(), "cpu": cpu_model(), "native_bf16": native_bf16(), "torch": torch.__version__,
            "platform": platform.platform(), "python": platform.python_version()}


def commit_of(tree: Path) -> str:
    """The short commit a checkout is at."""
    return subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()


def write_report(a: argparse.Namespace, script: str, results: dict) -> None:
    """Write {command, machine, threads, **results, load average} to `a.out` when given."""
    if a.out is None:
        return
    report = {
        "command": f"benchmarks/{script} --threads {a.threads} --repeats {a.repeats}",
        "machine": machine(),
        "threads": a.threads,
        **results,
        "load_average_at_end": os.getloadavg(),
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(report, indent=2) + "\n")
