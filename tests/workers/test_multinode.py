"""A real two-node Ray cluster: `ray start` a head and a second node on 127.0.0.1, point the
service at it with RAY_ADDRESS, and check a job ran on the second node.

The head offers no CPUs, so a job's actor (1 CPU) can only land on the second node; that node
also carries a custom resource, which is how the test tells it apart. Both nodes run in their
own process groups with their own temp folder and ports, and the test kills exactly those
groups at the end (never `ray stop`, which would stop every Ray instance on the machine).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest

_START_TIMEOUT_S = 120.0  # [s] one `ray start` on two loaded cores
_UP_TIMEOUT_S = 240.0  # [s] the service (MLflow, migrations, joining Ray)
_JOB_TIMEOUT_S = 240.0  # [s] a DWA evaluation on the smoke suite, worker start included
_NODE_RESOURCE = "cenav_second_node"


def _free_ports(n: int, taken: set[int]) -> list[int]:
    ports: list[int] = []
    while len(ports) < n:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port not in taken:
            taken.add(port)
            ports.append(port)
    return ports


def _ray_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS")}
    env.update(RAY_USAGE_STATS_ENABLED="0", OMP_NUM_THREADS="1")
    return env


@contextmanager
def _ray_node(args: list[str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    """`ray start --block ARGS` in its own process group; the group is killed on exit."""
    ray = Path(sys.executable).parent / "ray"
    with log.open("wb") as out:
        proc = subprocess.Popen([str(ray), "start", "--block", "--disable-usage-stats", *args], env=_ray_env(),
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + _START_TIMEOUT_S
        while "Ray runtime started" not in log.read_text(errors="replace"):
            assert proc.poll() is None, f"ray start exited {proc.returncode}:\n{log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, f"ray start not up:\n{log.read_text()[-3000:]}"
            time.sleep(0.5)
        yield proc
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):  # the node's reaper and processes share the group
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                continue
            time.sleep(1.0)  # let the raylet's children leave the group before the SIGKILL sweep


def _node_args(taken: set[int]) -> list[str]:
    node_manager, object_manager, agent, agent_grpc, runtime_env, metrics = _free_ports(6, taken)
    workers = _free_ports(12, taken)
    return ["--node-ip-address", "127.0.0.1", "--node-manager-port", str(node_manager),
            "--object-manager-port", str(object_manager), "--dashboard-agent-listen-port", str(agent),
            "--dashboard-agent-grpc-port", str(agent_grpc), "--runtime-env-agent-port", str(runtime_env),
            "--metrics-export-port", str(metrics), "--worker-port-list", ",".join(map(str, workers)),
            "--object-store-memory", str(100 * 1024**2)]


def _nodes(address: str) -> list[dict[str, object]]:
    """The alive nodes of the cluster at `address` (asked from a separate driver process)."""
    probe = ("import json, os, ray; ray.init(address=os.environ['RAY_ADDRESS'], log_to_driver=False); "
             "print(json.dumps([{'id': n['NodeID'], 'resources': n['Resources']} for n in ray.nodes() "
             "if n['Alive']]))")
    out = subprocess.run([sys.executable, "-c", probe], env={**_ray_env(), "RAY_ADDRESS": address},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[tuple[str, str]]:
    """(RAY_ADDRESS, id of the second node) of a fresh two-node cluster on loopback."""
    temp_dir = tempfile.mkdtemp(prefix="cnr", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    taken: set[int] = set()
    (gcs,) = _free_ports(1, taken)
    address = f"127.0.0.1:{gcs}"
    head = ["--head", "--port", str(gcs), "--num-cpus", "0",
            "--include-dashboard", "false", "--temp-dir", temp_dir, *_node_args(taken)]
    second = ["--address", address, "--num-cpus", "1", "--resources", json.dumps({_NODE_RESOURCE: 1}),
              "--temp-dir", temp_dir, *_node_args(taken)]
    try:
        with _ray_node(head, tmp_path / "head.log"), _ray_node(second, tmp_path / "second.log"):
            deadline = time.monotonic() + 60
            while True:
                nodes = _nodes(address)
                if len(nodes) == 2 or time.monotonic() > deadline:
                    break
                time.sleep(1.0)
            assert len(nodes) == 2, nodes
            (node_id,) = [n["id"] for n in nodes if _NODE_RESOURCE in n["resources"]]  # type: ignore[operator]
            yield address, str(node_id)
    finally:
        shutil.rmtree(temp_dir, ignore_errors=True)


@pytest.mark.slow
def test_a_job_submitted_to_the_service_runs_on_the_second_ray_node(cluster: tuple[str, str], tmp_path: Path) -> None:
    from mlflow import MlflowClient

    address, second_node = cluster
    taken: set[int] = set()
    api_port, mlflow_port, viewer_port = _free_ports(3, taken)
    env = {k: v for k, v in _ray_env().items() if k not in ("CENAV_API_TOKEN", "CENAV_MLFLOW_URI",
                                                           "CENAV_DATABASE_URL")}
    env.update(RAY_ADDRESS=address, CENAV_DATA_DIR=str(tmp_path / "data"), CENAV_PORT=str(api_port),
               CENAV_MLFLOW_PORT=str(mlflow_port), CENAV_VIEWER_PORT=str(viewer_port))
    log = tmp_path / "stack.log"
    with log.open("wb") as out:
        stack = subprocess.Popen([sys.executable, "-m", "server.launch"], env=env, stdout=out,
                                 stderr=subprocess.STDOUT, start_new_session=True,
                                 cwd=Path(__file__).resolve().parents[2])
    api = f"http://127.0.0.1:{api_port}"
    try:
        deadline = time.monotonic() + _UP_TIMEOUT_S
        while "CE-Nav is up" not in log.read_text():
            assert stack.poll() is None, f"the stack exited {stack.returncode}:\n{log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, f"not up:\n{log.read_text()[-3000:]}"
            time.sleep(0.5)
        resp = httpx.post(f"{api}/api/jobs", timeout=30, json={
            "kind": "evaluate", "spec": {"robot": "go2", "policy": "dwa", "suite": "smoke"}})
        assert resp.status_code == 201, resp.text
        job_id = resp.json()["id"]
        deadline = time.monotonic() + _JOB_TIMEOUT_S
        job = resp.json()
        while job["state"] not in ("succeeded", "failed", "cancelled"):
            assert time.monotonic() < deadline, job
            time.sleep(0.5)
            job = httpx.get(f"{api}/api/jobs/{job_id}", timeout=10).json()
        assert job["state"] == "succeeded", job
        run = MlflowClient(tracking_uri=f"http://127.0.0.1:{mlflow_port}").get_run(job["mlflow_run_id"])
        assert run.data.tags["cenav.ray_node_id"] == second_node
        assert "msr" in run.data.metrics
        job_log = (tmp_path / "data" / "jobs" / job_id / "job.log").read_text()
        assert f"Ray node {second_node}" in job_log
    finally:
        if stack.poll() is None:
            stack.send_signal(signal.SIGINT)
            try:
                stack.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(stack.pid, signal.SIGKILL)
                stack.wait(timeout=10)
