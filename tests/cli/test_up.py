"""`cenav-cli up` as a user runs it: URLs printed, every service answers, Ctrl-C stops them all."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

_UP_TIMEOUT_S = 180.0  # [s] MLflow + Ray + migrations on two loaded cores
_STOP_TIMEOUT_S = 20.0  # [s] after SIGINT, the whole process tree must be gone


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children() -> dict[int, list[int]]:
    """ppid -> pids of every process now (from /proc)."""
    tree: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        tree.setdefault(ppid, []).append(int(entry.name))
    return tree


def _descendants(pid: int) -> set[int]:
    tree, seen, todo = _children(), set(), [pid]
    while todo:
        for child in tree.get(todo.pop(), []):
            if child not in seen:
                seen.add(child)
                todo.append(child)
    return seen


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


@pytest.mark.slow
def test_up_serves_dashboard_api_mlflow_and_viewer_and_sigint_stops_the_whole_tree(tmp_path: Path) -> None:
    port, mlflow_port, viewer_port = free_port(), free_port(), free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_API_TOKEN",
                                                             "CENAV_MLFLOW_URI", "CENAV_DATABASE_URL")}
    env.update(CENAV_DATA_DIR=str(tmp_path / "data"), CENAV_PORT=str(port), CENAV_MLFLOW_PORT=str(mlflow_port),
               CENAV_VIEWER_PORT=str(viewer_port), CENAV_RAY_NUM_CPUS="1")
    log = tmp_path / "up.log"
    cli = Path(sys.executable).parent / "cenav-cli"
    with log.open("wb") as out:
        proc = subprocess.Popen([str(cli), "up"], env=env, stdout=out, stderr=subprocess.STDOUT)
    tree: set[int] = set()
    try:
        deadline = time.monotonic() + _UP_TIMEOUT_S
        while "CE-Nav is up" not in log.read_text() and time.monotonic() < deadline:
            assert proc.poll() is None, f"cenav-cli up exited {proc.returncode}:\n{log.read_text()[-3000:]}"
            time.sleep(0.5)
        text = log.read_text()
        assert "CE-Nav is up" in text, f"not up after {_UP_TIMEOUT_S:.0f} s:\n{text[-3000:]}"
        for url in (f"http://127.0.0.1:{port}/", f"http://127.0.0.1:{mlflow_port}",
                    f"http://127.0.0.1:{viewer_port}"):
            assert url in text, f"{url} not printed:\n{text}"

        health = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=10).json()
        assert health["status"] == "ok" and health["ray"] == "ok" and health["mlflow"] == "ok", health
        dashboard = httpx.get(f"http://127.0.0.1:{port}/", timeout=10)
        assert dashboard.status_code == 200 and "<html" in dashboard.text.lower()
        assert httpx.get(f"http://127.0.0.1:{viewer_port}/", timeout=10).status_code == 200
        assert httpx.get(f"http://127.0.0.1:{mlflow_port}/", timeout=10).status_code == 200
        to_viewer = httpx.get(f"http://127.0.0.1:{port}/viewer", timeout=10)
        assert to_viewer.status_code == 303 and to_viewer.headers["location"].startswith(
            f"http://127.0.0.1:{viewer_port}")
        opened = httpx.post(f"http://127.0.0.1:{port}/api/viewer", json={"run": "j-none"}, timeout=10)
        assert opened.status_code == 404  # loading a run is a (token-checked) POST

        # a dashboard tab's live stream stays open across the Ctrl-C: the stop must end it
        # (it used to hold the launcher until the wrapper SIGKILLed it after 60 s, orphaning MLflow)
        ended: list[float] = []

        def watch() -> None:
            with httpx.stream("GET", f"http://127.0.0.1:{port}/api/events", timeout=None) as resp:
                for _ in resp.iter_lines():
                    pass
            ended.append(time.monotonic())

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        time.sleep(1.0)
        assert not ended and watcher.is_alive()  # connected, waiting for events
        tree = _descendants(proc.pid)
        assert len(tree) >= 3, f"expected launcher, MLflow and Ray processes below cenav-cli, got {tree}"
        asked = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=_STOP_TIMEOUT_S)
        watcher.join(timeout=5)
        assert ended and ended[0] - asked < _STOP_TIMEOUT_S, "the open stream was not ended by the stop"
        assert "stopped" in log.read_text(), log.read_text()[-3000:]  # a clean stop, not the wrapper's kill
        assert proc.returncode == 0, log.read_text()[-3000:]
        deadline = time.monotonic() + 5.0  # reparented grandchildren finish exiting
        while _alive(tree) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = _alive(tree)
        assert not left, f"orphans after Ctrl-C: {[Path(f'/proc/{p}/cmdline').read_bytes()[:120] for p in left]}"
    finally:
        for pid in _alive(tree | ({proc.pid} if proc.poll() is None else set())):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait(timeout=10)


@pytest.mark.parametrize("taken", ["CENAV_PORT", "CENAV_VIEWER_PORT"])
def test_up_on_a_port_in_use_is_one_error_line_and_status_2_before_anything_starts(
    tmp_path: Path, taken: str
) -> None:
    import socket

    ports = {name: free_port() for name in ("CENAV_PORT", "CENAV_MLFLOW_PORT", "CENAV_VIEWER_PORT")}
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_MLFLOW_URI")}
    env.update({k: str(v) for k, v in ports.items()}, CENAV_DATA_DIR=str(tmp_path / "data"))
    cli = Path(sys.executable).parent / "cenav-cli"
    with socket.socket() as other:  # another stack's listener
        other.bind(("127.0.0.1", ports[taken]))
        other.listen()
        proc = subprocess.run([str(cli), "up"], env=env, capture_output=True, text=True, timeout=120)
    errors = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert proc.returncode == 2, errors
    assert errors == [f"error: port {ports[taken]} on 127.0.0.1 ({taken}) is in use (Address already in use): "
                      f"is another `cenav-cli up` running? Stop it, or set {taken} to a free port"]
    assert not (tmp_path / "data").exists()  # nothing started, nothing written


def test_up_on_a_data_folder_another_stack_holds_is_one_error_line_and_status_2(tmp_path: Path) -> None:
    import fcntl

    from server.launch import LOCK_NAME

    ports = {name: free_port() for name in ("CENAV_PORT", "CENAV_MLFLOW_PORT", "CENAV_VIEWER_PORT")}
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_MLFLOW_URI")}
    data = tmp_path / "data"
    env.update({k: str(v) for k, v in ports.items()}, CENAV_DATA_DIR=str(data))
    data.mkdir()
    cli = Path(sys.executable).parent / "cenav-cli"
    with (data / LOCK_NAME).open("w") as held:  # the first stack's lock, on other ports
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.write("4242\n")
        held.flush()
        proc = subprocess.run([str(cli), "up"], env=env, capture_output=True, text=True, timeout=120)
    errors = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert proc.returncode == 2, errors
    assert errors == [f"error: data folder {data.resolve()} is in use by another `cenav-cli up` (pid 4242); "
                      "stop it, or set CENAV_DATA_DIR to another folder"]
    assert sorted(p.name for p in data.iterdir()) == [LOCK_NAME]  # nothing started, nothing written


@pytest.mark.parametrize("held", [True, False])
def test_up_on_a_held_folder_and_its_ports_names_the_folder_and_writes_nothing(tmp_path: Path, held: bool) -> None:
    """A second `up` of the same stack (same folder, same ports) is told the folder is in
    use, not the port; a lock file left by a stopped stack (not held) does not count, and
    then the taken port is what is reported."""
    import fcntl
    import socket

    from server.launch import LOCK_NAME

    ports = {name: free_port() for name in ("CENAV_PORT", "CENAV_MLFLOW_PORT", "CENAV_VIEWER_PORT")}
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "CENAV_RAY_ADDRESS", "CENAV_MLFLOW_URI")}
    data = tmp_path / "data"
    env.update({k: str(v) for k, v in ports.items()}, CENAV_DATA_DIR=str(data))
    data.mkdir()
    (data / LOCK_NAME).write_text("4242\n")
    cli = Path(sys.executable).parent / "cenav-cli"
    with (data / LOCK_NAME).open("r") as lock, socket.socket() as api:
        if held:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        api.bind(("127.0.0.1", ports["CENAV_PORT"]))
        api.listen()
        proc = subprocess.run([str(cli), "up"], env=env, capture_output=True, text=True, timeout=120)
    errors = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert proc.returncode == 2, errors
    if held:
        assert errors == [f"error: data folder {data.resolve()} is in use by another `cenav-cli up` (pid 4242); "
                          "stop it, or set CENAV_DATA_DIR to another folder"]
    else:
        assert len(errors) == 1 and errors[0].startswith(f"error: port {ports['CENAV_PORT']} on 127.0.0.1 (CENAV_PORT)")
    assert sorted(p.name for p in data.iterdir()) == [LOCK_NAME]
    assert (data / LOCK_NAME).read_text() == "4242\n"  # nothing written


@pytest.mark.parametrize(("args", "env_extra", "says"), [
    (["--port", "70000"], {}, "error: CENAV_PORT=70000: Input should be less than or equal to 65535"),
    ([], {"CENAV_VIEWER_PORT": "abc"}, "error: CENAV_VIEWER_PORT=abc: Input should be a valid integer"),
    (["--data-dir", "{tmp}/a-file"], {}, "error: data folder {tmp}/a-file is a file, not a folder"),
])
def test_up_with_a_bad_port_or_a_file_for_a_data_folder_is_one_error_line_and_status_2(
        tmp_path: Path, args: list[str], env_extra: dict[str, str], says: str) -> None:
    (tmp_path / "a-file").write_text("not a folder\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("CENAV_") and k != "RAY_ADDRESS"}
    env.update(CENAV_DATA_DIR=str(tmp_path / "data"), **env_extra)
    cli = Path(sys.executable).parent / "cenav-cli"
    proc = subprocess.run([str(cli), "up", *(a.format(tmp=tmp_path) for a in args)], env=env,
                          capture_output=True, text=True, timeout=120)
    errors = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert proc.returncode == 2, errors
    assert len(errors) == 1 and errors[0].startswith(says.format(tmp=tmp_path)), errors  # no traceback
    assert not (tmp_path / "data").exists()


def test_the_hard_stop_kills_every_process_group_below_the_launcher_not_only_its_own() -> None:
    """`up`'s last resort after its stop timeout: MLflow lives in a session of its own, so a
    kill of the launcher's group alone left it running, holding its port."""
    from cenav.cli.service import _kill_tree_groups

    launcher = subprocess.Popen([sys.executable, "-c", (
        "import subprocess, sys, time\n"
        "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'], start_new_session=True)\n"
        "time.sleep(120)\n")], start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while not _descendants(launcher.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        (own_session,) = _descendants(launcher.pid)
        assert os.getpgid(own_session) == own_session != launcher.pid  # the MLflow-like child
        _kill_tree_groups(launcher.pid)
        launcher.wait(timeout=10)
        deadline = time.monotonic() + 10
        while _alive({own_session}) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive({own_session})
    finally:
        for pid in _alive(_descendants(launcher.pid) | {launcher.pid}):
            os.kill(pid, signal.SIGKILL)
