"""How long a cancel of a running adapt takes, through the service, before and after a change.

For each checkout (`--before`, e.g. a `git worktree` of the older commit, and `--after`, this
one): `cenav-cli up` on an empty data folder and its own loopback ports, imports from that
checkout (PYTHONPATH), one torch thread. Then `--trials` times: `POST /api/jobs` a go2
pure-rl adapt at `--envs` envs, wait for the progress message of iteration k (k = 1, 2, ...),
wait `delay` seconds more (0, 3, 8, ...: early rollout, late rollout, inside the update),
`POST /api/jobs/ID/cancel`, and time until the job is final. The job's last
`time/collect_s` and `time/update_s` show how long one iteration took.

    git worktree add --detach /tmp/before <old-commit>
    .venv/bin/python benchmarks/cancel_latency.py --before /tmp/before \
        --out results/bench/cancel_latency.json
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
from timing import commit_of, machine  # a sibling module

_DELAYS_S = (0.0, 3.0, 8.0)  # [s] after iteration k's progress message


def _wait_up(proc: subprocess.Popen, log: Path, timeout_s: float = 300.0) -> None:
    deadline = time.monotonic() + timeout_s
    while "CE-Nav is up" not in log.read_text():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"cenav-cli up did not start:\n{log.read_text()[-2000:]}")
        time.sleep(0.5)


def _trial(api: str, envs: int, k: int, delay_s: float) -> dict[str, object]:
    spec = {"robot": "go2", "variant": "pure-rl", "iterations": 1000, "num_envs": envs}
    job_id = httpx.post(f"{api}/api/jobs", json={"kind": "adapt", "spec": spec}, timeout=30).json()["id"]
    while not (job := httpx.get(f"{api}/api/jobs/{job_id}", timeout=10).json())["message"].startswith(f"iteration {k} "):
        if job["state"] not in ("queued", "running"):
            raise RuntimeError(f"job {job_id} ended before iteration {k}: {job}")
        time.sleep(0.05)
    time.sleep(delay_s)
    t0 = time.monotonic()
    httpx.post(f"{api}/api/jobs/{job_id}/cancel", timeout=10).raise_for_status()
    while (job := httpx.get(f"{api}/api/jobs/{job_id}", timeout=10).json())["state"] not in (
            "cancelled", "failed", "succeeded"):
        time.sleep(0.05)
    m = job.get("metrics") or {}
    return {"job": job_id, "after_iteration": k, "delay_s": delay_s, "latency_s": round(time.monotonic() - t0, 2),
            "state": job["state"], "message": job["message"], "collect_s": m.get("time/collect_s"),
            "update_s": m.get("time/update_s")}


def measure(tree: Path, port: int, envs: int, trials: int) -> dict[str, object]:
    """Every trial on one stack of checkout `tree` (API on `port`, MLflow and viewer above it)."""
    with tempfile.TemporaryDirectory(prefix="cenav-cancel-") as tmp:
        log = Path(tmp) / "up.log"
        env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_API_TOKEN")}
        env.update(PYTHONPATH=str(tree), OMP_NUM_THREADS="1", CENAV_DATA_DIR=str(Path(tmp) / "data"),
                   CENAV_PORT=str(port), CENAV_MLFLOW_PORT=str(port + 1), CENAV_VIEWER_PORT=str(port + 2))
        cli = Path(sys.executable).parent / "cenav-cli"
        with log.open("wb") as out:
            up = subprocess.Popen([str(cli), "up"], cwd=tree, env=env, stdout=out, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        try:
            _wait_up(up, log)
            runs = []
            for i in range(trials):
                runs.append(_trial(f"http://127.0.0.1:{port}", envs, i + 1, _DELAYS_S[i % len(_DELAYS_S)]))
                print(json.dumps(runs[-1]), flush=True)
        finally:
            up.send_signal(signal.SIGINT)
            try:
                up.wait(timeout=120)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
    return {"commit": commit_of(tree), "runs": runs,
            "median_latency_s": sorted(r["latency_s"] for r in runs)[len(runs) // 2]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, required=True, help="checkout of the older commit")
    ap.add_argument("--after", type=Path, default=Path(__file__).resolve().parent.parent)
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--port", type=int, default=29100, help="API port of the first stack (+100 for the second)")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    if a.envs < 1 or a.trials < 1:
        ap.error("--envs and --trials must be >= 1")
    report = {"command": "benchmarks/cancel_latency.py " + " ".join(sys.argv[1:]), "machine": machine(),
              "envs": a.envs, "before": measure(a.before, a.port, a.envs, a.trials),
              "after": measure(a.after, a.port + 100, a.envs, a.trials)}
    text = json.dumps(report, indent=1)
    if a.out:
        a.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
