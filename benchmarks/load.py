"""Bounded load test of the CE-Nav service on loopback (issue 6, "Load").

Fires `--jobs` (200) concurrent real job submissions (`evaluate` DWA on suite `smoke`) and
holds `--watchers` (50) concurrent SSE streams on `/api/events`, while sampling the latency of
`GET /api/jobs` ten times a second from a separate process. Then checks that every submitted job is recorded, counts 5xx
answers, cancels the jobs it left queued or running, and stops the stack it started.

Without `--server` it starts the embedded stack (`python -m server.launch`: real Ray, real
MLflow server, SQLite) on free loopback ports with its data in a temporary folder.

    .venv/bin/python benchmarks/load.py              # embedded stack, human-readable report
    .venv/bin/python benchmarks/load.py --json       # one JSON object
    .venv/bin/python benchmarks/load.py --server http://127.0.0.1:8765

Exit status 0 when the targets hold (no lost job, no 5xx, p95 of GET /api/jobs < 200 ms).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx

P95_TARGET_MS = 200.0  # [ms] issue 6, "Load"
JOB = {"kind": "evaluate", "spec": {"robot": "go2", "policy": "dwa", "suite": "smoke"},
       "submitted_by": "benchmarks/load.py"}


@dataclass
class Report:
    """What one load run measured."""

    server: str
    jobs_submitted: int = 0
    jobs_accepted: int = 0
    jobs_recorded: int = 0
    jobs_lost: list[str] = field(default_factory=list)
    submit_errors: list[str] = field(default_factory=list)
    submit_p50_ms: float = 0.0
    submit_p95_ms: float = 0.0
    status_5xx: int = 0
    list_samples: int = 0
    list_p50_ms: float = 0.0
    list_p95_ms: float = 0.0
    list_max_ms: float = 0.0
    list_p95_burst_ms: float = 0.0  # while the submissions are in flight
    list_p95_after_ms: float = 0.0  # after the last submission answered
    load_avg_1min: float = 0.0  # machine load when the run ended (other processes share the CPUs)
    watchers: int = 0
    watchers_connected: int = 0
    watcher_events_total: int = 0
    watcher_events_min: int = 0
    jobs_cancelled: int = 0
    duration_s: float = 0.0
    ok: bool = False


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _pct(values: list[float], q: float) -> float:
    """The q-quantile (0..1) of `values`, nearest rank."""
    if not values:
        return 0.0
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q * len(ordered) + 0.5) - 1))]


class EmbeddedStack:
    """`python -m server.launch` on free loopback ports, data in a temporary folder."""

    def __init__(self, max_running: int) -> None:
        self.tmp = tempfile.TemporaryDirectory(prefix="cenav-load-")
        self.port = _free_port()
        env = {**os.environ, "CENAV_DATA_DIR": self.tmp.name, "CENAV_HOST": "127.0.0.1",
               "CENAV_PORT": str(self.port), "CENAV_MLFLOW_PORT": str(_free_port()),
               "CENAV_VIEWER_PORT": str(_free_port()), "CENAV_API_TOKEN": ""}
        if max_running:
            env["CENAV_MAX_RUNNING_JOBS"] = str(max_running)
        self.log = Path(self.tmp.name) / "launch.log"
        root = Path(__file__).resolve().parent.parent
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen([sys.executable, "-m", "server.launch"], cwd=root, env=env,
                                         stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        self.url = f"http://127.0.0.1:{self.port}"

    def wait_healthy(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server.launch exited ({self.proc.returncode}):\n{self.log.read_text()[-2000:]}")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=2.0).json().get("status") == "ok":
                    return
            except (httpx.HTTPError, ValueError):
                pass
            time.sleep(0.5)
        raise RuntimeError(f"stack not healthy after {timeout_s:.0f} s:\n{self.log.read_text()[-2000:]}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)  # what Ctrl-C does: the launcher stops everything
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.tmp.cleanup()


async def _submit(client: httpx.AsyncClient, i: int, rep: Report, ids: list[str], lat: list[float],
                  start: asyncio.Event) -> None:
    await start.wait()
    t0 = time.perf_counter()
    try:
        r = await client.post("/api/jobs", json=JOB, headers={"Idempotency-Key": f"load-{os.getpid()}-{i}"})
    except httpx.HTTPError as exc:
        rep.submit_errors.append(f"{type(exc).__name__}: {exc}")
        return
    lat.append(1000 * (time.perf_counter() - t0))
    if r.status_code >= 500:
        rep.status_5xx += 1
    if r.status_code in (200, 201):
        ids.append(r.json()["id"])
    else:
        rep.submit_errors.append(f"{r.status_code}: {r.text[:200]}")


async def _watch(client: httpx.AsyncClient, seconds: float, rep: Report, counts: list[int],
                 start: asyncio.Event) -> None:
    """Read `/api/events` for `seconds`; count `event: job` messages."""
    n = 0
    try:
        async with client.stream("GET", "/api/events", timeout=httpx.Timeout(10.0, read=seconds + 20)) as r:
            if r.status_code >= 500:
                rep.status_5xx += 1
            if r.status_code != 200:
                return
            rep.watchers_connected += 1
            try:
                async with asyncio.timeout(seconds):
                    async for line in r.aiter_lines():
                        if line.startswith("event: job"):
                            n += 1
            except TimeoutError:
                pass
    except httpx.HTTPError:
        pass
    finally:
        counts.append(n)


def _sampler_process(server: str, token: str | None, stop: Any, submitted: Any, out: Any,
                     period_s: float = 0.1) -> None:
    """GET /api/jobs (first page of 50) every `period_s` until `stop`, open loop, in its own process.

    Requests start on a fixed clock whether or not the previous one has answered, so a slow
    spell is sampled as often as a quiet one (a closed loop would hide it behind one sample).
    The process has its own event loop: the load generator's work does not delay the timing.
    Sends a list of (latency [ms] | None on transport error, during the burst, status) to `out`.
    """

    async def main() -> list[tuple[float | None, bool, int]]:
        samples: list[tuple[float | None, bool, int]] = []
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        async with httpx.AsyncClient(base_url=server, headers=headers, timeout=httpx.Timeout(30.0)) as client:

            async def one() -> None:
                in_burst = not submitted.is_set()
                t0 = time.perf_counter()
                try:
                    r = await client.get("/api/jobs", params={"limit": 50})
                except httpx.HTTPError:
                    samples.append((None, in_burst, 0))
                    return
                samples.append((1000 * (time.perf_counter() - t0), in_burst, r.status_code))

            tasks = []
            while not stop.is_set():
                tasks.append(asyncio.create_task(one()))
                await asyncio.sleep(period_s)
            await asyncio.gather(*tasks)
        return samples

    out.send(asyncio.run(main()))
    out.close()


async def _recorded(client: httpx.AsyncClient) -> set[str]:
    ids: set[str] = set()
    offset = 0
    while True:
        page = (await client.get("/api/jobs", params={"limit": 500, "offset": offset})).json()
        ids.update(j["id"] for j in page["items"])
        offset += len(page["items"])
        if not page["items"] or offset >= page["total"]:
            return ids


async def run_load(server: str, jobs: int, watchers: int, watch_s: float, token: str | None) -> Report:
    """The load phase against `server`; returns the report (without `ok`)."""
    rep = Report(server=server, jobs_submitted=jobs, watchers=watchers)
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    limits = httpx.Limits(max_connections=jobs + watchers + 20, max_keepalive_connections=jobs + watchers + 20)
    t_begin = time.monotonic()
    async with httpx.AsyncClient(base_url=server, headers=headers, limits=limits,
                                 timeout=httpx.Timeout(60.0)) as client:
        start, submitted = asyncio.Event(), asyncio.Event()
        burst: list[bool] = []
        ids: list[str] = []
        submit_lat: list[float] = []
        list_lat: list[float] = []
        counts: list[int] = []
        watch_tasks = [asyncio.create_task(_watch(client, watch_s, rep, counts, start)) for _ in range(watchers)]
        ctx = mp.get_context("spawn")
        p_stop, p_submitted = ctx.Event(), ctx.Event()
        recv, send = ctx.Pipe(duplex=False)
        sampler = ctx.Process(target=_sampler_process, args=(server, token, p_stop, p_submitted, send), daemon=True)
        sampler.start()
        await asyncio.sleep(1.0)  # watchers connected before the burst, so they see it
        submits = [asyncio.create_task(_submit(client, i, rep, ids, submit_lat, start)) for i in range(jobs)]
        start.set()
        await asyncio.gather(*submits)
        submitted.set()
        p_submitted.set()
        await asyncio.gather(*watch_tasks)
        p_stop.set()
        samples = await asyncio.to_thread(recv.recv)
        sampler.join(timeout=10)
        for ms, in_burst, status in samples:
            if ms is None:
                rep.submit_errors.append("GET /api/jobs: transport error")
                continue
            list_lat.append(ms)
            burst.append(in_burst)
            rep.status_5xx += status >= 500

        rep.jobs_accepted = len(ids)
        recorded = await _recorded(client)
        rep.jobs_recorded = len(set(ids) & recorded)
        rep.jobs_lost = sorted(set(ids) - recorded)
        for job_id in ids:  # clean up: cancel what is still queued or running
            r = await client.post(f"/api/jobs/{job_id}/cancel")
            if r.status_code >= 500:
                rep.status_5xx += 1
            elif r.status_code == 200 and r.json().get("state") == "cancelled":
                rep.jobs_cancelled += 1
    rep.submit_p50_ms, rep.submit_p95_ms = _pct(submit_lat, 0.5), _pct(submit_lat, 0.95)
    rep.list_samples = len(list_lat)
    rep.list_p50_ms, rep.list_p95_ms = _pct(list_lat, 0.5), _pct(list_lat, 0.95)
    rep.list_max_ms = max(list_lat, default=0.0)
    rep.list_p95_burst_ms = _pct([v for v, b in zip(list_lat, burst, strict=True) if b], 0.95)
    rep.list_p95_after_ms = _pct([v for v, b in zip(list_lat, burst, strict=True) if not b], 0.95)
    rep.load_avg_1min = os.getloadavg()[0]
    rep.watcher_events_total = sum(counts)
    rep.watcher_events_min = min(counts, default=0)
    rep.duration_s = time.monotonic() - t_begin
    return rep


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--server", help="API URL (default: start the embedded stack on free loopback ports)")
    ap.add_argument("--jobs", type=int, default=200, help="concurrent job submissions (default 200)")
    ap.add_argument("--watchers", type=int, default=50, help="concurrent SSE watchers (default 50)")
    ap.add_argument("--watch-seconds", type=float, default=20.0, help="how long each watcher reads [s]")
    ap.add_argument("--max-running", type=int, default=0,
                    help="CENAV_MAX_RUNNING_JOBS of the embedded stack (0: its default, the CPU count)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if not (1 <= args.jobs <= 1000 and 0 <= args.watchers <= 200 and 0 < args.watch_seconds <= 60):
        ap.error("bounds: 1 <= --jobs <= 1000, 0 <= --watchers <= 200, 0 < --watch-seconds <= 60")

    stack = None
    server = args.server
    t_setup = time.monotonic()
    try:
        if server is None:
            stack = EmbeddedStack(args.max_running)
            stack.wait_healthy(timeout_s=150.0)
            server = stack.url
        setup_s = time.monotonic() - t_setup
        rep = asyncio.run(run_load(server.rstrip("/"), args.jobs, args.watchers, args.watch_seconds,
                                   os.environ.get("CENAV_API_TOKEN")))
    finally:
        if stack is not None:
            stack.stop()
    rep.ok = (not rep.jobs_lost and rep.jobs_accepted == rep.jobs_submitted and rep.status_5xx == 0
              and rep.list_p95_ms < P95_TARGET_MS and rep.watchers_connected == rep.watchers)
    out: dict[str, Any] = {**asdict(rep), "setup_s": round(setup_s, 1), "p95_target_ms": P95_TARGET_MS}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"server {rep.server}  (stack start {setup_s:.1f} s, load phase {rep.duration_s:.1f} s)")
        print(f"jobs: submitted {rep.jobs_submitted}, accepted {rep.jobs_accepted}, recorded {rep.jobs_recorded}, "
              f"lost {len(rep.jobs_lost)}, cancelled at the end {rep.jobs_cancelled}")
        print(f"POST /api/jobs latency: p50 {rep.submit_p50_ms:.0f} ms, p95 {rep.submit_p95_ms:.0f} ms")
        print(f"GET /api/jobs latency over {rep.list_samples} samples: p50 {rep.list_p50_ms:.1f} ms, "
              f"p95 {rep.list_p95_ms:.1f} ms, max {rep.list_max_ms:.1f} ms (target p95 < {P95_TARGET_MS:.0f} ms)")
        print(f"  p95 during the submission burst {rep.list_p95_burst_ms:.1f} ms, after it "
              f"{rep.list_p95_after_ms:.1f} ms; machine load average {rep.load_avg_1min:.1f} "
              f"on {os.cpu_count()} CPUs")
        print(f"SSE watchers: {rep.watchers_connected}/{rep.watchers} connected, {rep.watcher_events_total} job "
              f"events received (min {rep.watcher_events_min} per watcher)")
        print(f"5xx answers: {rep.status_5xx}; submit errors: {len(rep.submit_errors)}")
        for e in rep.submit_errors[:5]:
            print(f"  {e}")
        print("OK" if rep.ok else "FAILED")
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
