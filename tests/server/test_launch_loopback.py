"""The embedded stack (`python -m server.launch`, what `cenav-cli up` runs) listens on loopback
only: every listening TCP socket of every process in its tree (API, MLflow, viewer, Ray's GCS,
raylet, agents and workers) is bound to 127.0.0.1 or ::1."""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

_UP_TIMEOUT_S = 180.0  # [s] MLflow + Ray + migrations on two loaded cores


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _descendants(pid: int) -> set[int]:
    """`pid` and every process below it (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    seen, todo = {pid}, [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in seen:
                seen.add(child)
                todo.append(child)
    return seen


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return inodes
    for fd in fds:
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _address(hex_addr: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    """An address of /proc/net/tcp{,6}: 32-bit words in host (little-endian) byte order."""
    raw = bytes.fromhex(hex_addr)
    swapped = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
    return ipaddress.ip_address(swapped)


def _listening() -> dict[int, tuple[str, int]]:
    """inode -> (address, port) of every listening TCP socket of this network namespace."""
    out = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], int(fields[9])
            if state == "0A":  # TCP_LISTEN
                host, port = local.split(":")
                out[inode] = (str(_address(host)), int(port, 16))
    return out


def _is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


def _stack_sockets(root: int) -> list[tuple[str, int, str, int]]:
    """(process name, pid, address, port) of each listening socket of `root`'s tree."""
    listening = _listening()
    rows = []
    for pid in sorted(_descendants(root)):
        try:
            name = Path(f"/proc/{pid}/comm").read_text().strip()
        except OSError:
            continue
        for inode in _socket_inodes(pid):
            if inode in listening:
                rows.append((name, pid, *listening[inode]))
    return rows


@pytest.mark.slow
def test_every_socket_of_the_embedded_stack_listens_on_loopback_only(tmp_path: Path) -> None:
    port, mlflow_port, viewer_port = _free_port(), _free_port(), _free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_API_TOKEN",
                                                             "CENAV_MLFLOW_URI", "CENAV_DATABASE_URL", "CENAV_HOST")}
    env.update(CENAV_DATA_DIR=str(tmp_path / "data"), CENAV_PORT=str(port), CENAV_MLFLOW_PORT=str(mlflow_port),
               CENAV_VIEWER_PORT=str(viewer_port), CENAV_RAY_NUM_CPUS="1", OMP_NUM_THREADS="1")
    log = tmp_path / "launch.log"
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "server.launch"], env=env, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + _UP_TIMEOUT_S
        while "CE-Nav is up" not in log.read_text() and time.monotonic() < deadline:
            assert proc.poll() is None, f"launcher exited {proc.returncode}:\n{log.read_text()[-3000:]}"
            time.sleep(0.5)
        assert "CE-Nav is up" in log.read_text(), log.read_text()[-3000:]
        health = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=10).json()
        assert health["ray"] == "ok" and health["mlflow"] == "ok", health
        # Ray starts its agents and idle workers in the background: wait until they listen
        deadline = time.monotonic() + 30.0
        while True:
            rows = _stack_sockets(proc.pid)
            names = {r[0] for r in rows}
            if {"gcs_server", "raylet"} <= names and any(n.startswith("ray::") for n in names):
                break
            assert time.monotonic() < deadline, f"Ray processes not all listening: {rows}"
            time.sleep(0.5)
        ports = {r[3] for r in rows}
        assert {port, mlflow_port, viewer_port} <= ports, rows  # API, MLflow and viewer are in the list
        exposed = [r for r in rows if not _is_loopback(r[2])]
        assert not exposed, f"listening beyond loopback: {exposed}"
    finally:
        tree = _descendants(proc.pid)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
        for pid in tree - {proc.pid}:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
