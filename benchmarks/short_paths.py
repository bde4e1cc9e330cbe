"""Wall-clock of the short paths a user waits on, before and after a change, in one run.

Six measurements, each in a fresh process that imports one checkout's `cenav` (`--before`,
e.g. a `git worktree` of the older commit, and `--after`, this one), alternating, `--runs`
times each, at one torch thread (the service's setting):

- `raster`: `cenav.world.occupancy.rasterise` of the four `paper` levels (40 m, 0.05 m cells,
  inflated by 0.35 m), the grid behind every start-goal sampler and path search;
- `eval_dwa`, `eval_velflow`: `cenav-cli eval --policy dwa|ge-velflow --robot go2 --suite
  quick --json` (40 episodes), its `wall_time_s`; the metrics of both checkouts must agree;
- `eval_dwa_smoke`: the same on the `smoke` suite (4 episodes), the size of a first try;
- `up`: `cenav-cli up` on an empty data folder until it prints "CE-Nav is up" (MLflow,
  viewer, Ray, schema, API), then Ctrl-C; what every session on the service starts with;
- `adapt`: `cenav-cli adapt --robot go2 --variant pure-rl --iterations 10 --envs 8`, the
  process's wall-clock: environment set-up, 10 PPO iterations and the final validation on
  `quick`, what a short job on the service costs before its first number.

    git worktree add --detach /tmp/before <old-commit>
    .venv/bin/python benchmarks/short_paths.py --before /tmp/before --runs 3 \
        --out results/bench/short_paths.json [--only eval_dwa,adapt]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import CLI_CODE, commit_of, json_tail, machine  # a sibling module

_RASTER = """
import json, time
from cenav.eval.suite import SUITES, suite_worlds
from cenav.world.occupancy import rasterise
world = suite_worlds(SUITES["paper"])
t0 = time.perf_counter()
cells = [int(rasterise(world, w, 0.05, 0.35).sum()) for w in range(world.num_worlds)]
print(json.dumps({"s": time.perf_counter() - t0, "occupied": cells}))
"""


_KINDS = ("raster", "eval_dwa", "eval_dwa_smoke", "eval_velflow", "adapt", "up")


def _python(tree: Path, args: list[str]) -> tuple[str, float]:
    """stdout and wall-clock [s] of `python args` with `tree` first on the path, 1 thread."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True, check=True).stdout
    return out, time.perf_counter() - t0


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _up(tree: Path) -> float:
    """Seconds from `cenav-cli up` (fresh data folder, free loopback ports) to its banner."""
    import signal

    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("CENAV_", "RAY_"))}
        env.update(PYTHONPATH=str(tree), OMP_NUM_THREADS="1", CENAV_DATA_DIR=str(Path(tmp) / "data"),
                   CENAV_PORT=str(_free_port()), CENAV_MLFLOW_PORT=str(_free_port()),
                   CENAV_VIEWER_PORT=str(_free_port()))
        log = Path(tmp) / "up.log"
        t0 = time.perf_counter()
        with log.open("wb") as out:
            proc = subprocess.Popen([sys.executable, "-c", CLI_CODE, "up"], cwd=tree, env=env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        try:
            while "CE-Nav is up" not in log.read_text():
                if proc.poll() is not None or time.perf_counter() - t0 > 300:
                    raise RuntimeError(f"cenav-cli up in {tree} did not come up:\n{log.read_text()[-2000:]}")
                time.sleep(0.1)
            wall = time.perf_counter() - t0
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=120)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        return wall


def _measure(tree: Path, what: str) -> dict:
    if what == "up":
        return {"s": _up(tree), "check": None}
    if what == "raster":
        d = json_tail(_python(tree, ["-c", _RASTER])[0])
        return {"s": d["s"], "check": d["occupied"]}
    if what in ("eval_dwa", "eval_velflow", "eval_dwa_smoke"):
        policy = "ge-velflow" if what == "eval_velflow" else "dwa"
        suite = "smoke" if what == "eval_dwa_smoke" else "quick"
        d = json_tail(_python(tree, ["-c", CLI_CODE, "eval", "--policy", policy, "--robot", "go2", "--suite", suite,
                                 "--json"])[0])
        return {"s": d["wall_time_s"], "check": d["metrics"]}
    with tempfile.TemporaryDirectory() as tmp:
        out, wall = _python(tree, ["-c", CLI_CODE, "adapt", "--robot", "go2", "--variant", "pure-rl", "--iterations",
                                   "10", "--envs", "8", "--threads", "1", "--out", str(Path(tmp) / "run"), "--json"])
    d = json_tail(out)
    return {"s": wall, "check": {k: v for k, v in d["metrics"].items() if k.startswith("val/")}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, required=True, help="checkout of the code before the change")
    ap.add_argument("--after", type=Path, default=Path(__file__).resolve().parents[1], help="checkout after it")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="write the JSON report here")
    ap.add_argument("--only", default=",".join(_KINDS), help=f"comma-separated subset of {', '.join(_KINDS)}")
    a = ap.parse_args()
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    kinds = tuple(k.strip() for k in a.only.split(",") if k.strip())
    if not kinds or set(kinds) - set(_KINDS):
        ap.error(f"--only takes a comma-separated subset of {', '.join(_KINDS)}, got {a.only!r}")
    trees = {"before": a.before.resolve(), "after": a.after.resolve()}
    runs: dict[str, dict[str, list[dict]]] = {k: {w: [] for w in kinds} for k in trees}
    for i in range(a.runs):  # alternate, so that a drift of the machine hits both alike
        for what in kinds:
            for name, tree in trees.items():
                r = _measure(tree, what)
                runs[name][what].append(r)
                print(f"run {i + 1} {what:<12} {name:<6} {r['s']:7.2f} s", flush=True)
    report: dict = {
        "command": f"benchmarks/short_paths.py --before <worktree> --runs {a.runs} --only {','.join(kinds)}",
        "machine": machine(),
        "threads": 1,
    }
    for name, tree in trees.items():
        report[name] = {"commit": commit_of(tree)} | {
            what: {"median_s": statistics.median(r["s"] for r in rs), "runs_s": [r["s"] for r in rs],
                   "check": rs[0]["check"]}
            for what, rs in runs[name].items()
        }
    for what in kinds:
        b, c = report["before"][what], report["after"][what]
        same = "same results" if b["check"] == c["check"] else "RESULTS DIFFER"
        print(f"{what:<12} median {b['median_s']:7.2f} s -> {c['median_s']:7.2f} s "
              f"({b['median_s'] / c['median_s']:.2f}x, {same})")
    report["load_average_at_end"] = os.getloadavg()
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
