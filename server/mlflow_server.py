"""The embedded MLflow tracking server: a subprocess on loopback, SQLite store, served artifacts."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from server.mlflow_client import ping

__all__ = ["start_mlflow_server", "stop_process", "wait_healthy"]


def start_mlflow_server(data_dir: Path, port: int, host: str = "127.0.0.1",
                        log_file: Path | None = None) -> subprocess.Popen[bytes]:
    """Start `mlflow server` (backend sqlite:///<data_dir>/mlflow.db, artifacts in <data_dir>/artifacts).

    Workers log to it over HTTP; artifacts are uploaded through it (`--serve-artifacts`).
    """
    data_dir = data_dir.resolve()
    data_dir.mkdir(parents=True, exist_ok=True)
    (data_dir / "artifacts").mkdir(exist_ok=True)
    cmd = [
        sys.executable, "-m", "mlflow", "server",
        "--backend-store-uri", f"sqlite:///{data_dir / 'mlflow.db'}",
        "--artifacts-destination", str(data_dir / "artifacts"),
        "--serve-artifacts", "--host", host, "--port", str(port), "--workers", "1",
    ]
    out = (log_file or data_dir / "mlflow-server.log").open("ab")
    # no job runner: it forks ~8 huey consumer processes for GenAI jobs CE-Nav never submits
    env = {**os.environ, "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR": "false",
           "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)


def wait_healthy(uri: str, proc: subprocess.Popen[bytes] | None = None, timeout_s: float = 90.0) -> None:
    """Block until the server at `uri` answers `/health`; RuntimeError after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if ping(uri, timeout=1.0):
            return
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"MLflow server exited with status {proc.returncode}")
        time.sleep(0.3)
    raise RuntimeError(f"MLflow server at {uri} not healthy after {timeout_s:.0f} s")


def stop_process(proc: subprocess.Popen[bytes], timeout_s: float = 10.0) -> None:
    """SIGTERM the process group, SIGKILL after `timeout_s`."""
    import signal

    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=timeout_s)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=timeout_s)
