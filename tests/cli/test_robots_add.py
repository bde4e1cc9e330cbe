"""`cenav-cli robots add FILE`: into the local store without a service, over REST with one;
and a differential-drive robot added by POST /api/robots runs an adapt and an evaluate job
within its (min, max) limits (uvicorn + Ray + MLflow)."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import yaml
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.embodiments import get_profile

runner = CliRunner()


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])

# A differential-drive base: reverses at 0.5 m/s, drives at 1.0 m/s, cannot strafe. Its
# wheel controller lags and is noisy in yaw; lateral noise is modelled too, which the plant
# must not turn into motion.
DIFF_DRIVE = {
    "name": "diffdrive", "radius": 0.3,
    "limits": {"vx": [-0.5, 1.0], "vy": 0, "vyaw": 1.0},
    "controller": {"latency": 0.05, "time_constant": {"vx": 0.2, "vy": 0.2, "vyaw": 0.15},
                   "tracking_gain": {"vx": 0.95, "vy": 1.0, "vyaw": 0.9},
                   "noise_std": {"vx": 0.0, "vy": 0.1, "vyaw": 0.05}},
    "source": "test: a differential-drive base",
}


@pytest.fixture
def no_service(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """An empty local store, and nothing listening at the default service address."""
    store = tmp_path / "robots"
    monkeypatch.setenv("CENAV_ROBOTS_DIR", str(store))
    monkeypatch.setenv("CENAV_SERVER", f"http://127.0.0.1:{free_port()}")
    return store


def _profile_file(tmp_path: Path, document: dict, name: str = "diffdrive.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(document))
    return path


def test_robots_add_without_a_service_stores_the_robot_locally_for_library_commands(
        no_service: Path, tmp_path: Path) -> None:
    out = runner.invoke(_app, ["robots", "add", str(_profile_file(tmp_path, DIFF_DRIVE)), "--json"])
    assert out.exit_code == 0, out.output
    added = json.loads(out.output)
    assert added["where"] == "local" and Path(added["path"]) == no_service / "diffdrive.yaml"
    assert added["warning"] is None  # 0.30 m fits the paper suite's 0.35 m selection
    assert added["limits"] == {"vx": [-0.5, 1.0], "vy": 0.0, "vyaw": 1.0}
    # the library finds it by name now
    assert get_profile("diffdrive").limits.lower == (-0.5, 0.0, -1.0)
    te = runner.invoke(_app, ["tracking-error", "--robot", "diffdrive", "--json", "--trials", "16"])
    assert te.exit_code == 0, te.output
    assert json.loads(te.output)["limits"]["vx"] == [-0.5, 1.0]
    listed = runner.invoke(_app, ["robots", "--json", "--trials", "16"])
    assert listed.exit_code == 0, listed.output
    names = [r["name"] for r in json.loads(listed.output)["robots"]]
    assert names == ["go2", "spot", "magicdog", "h1", "hummingbird", "diffdrive"]
    table = runner.invoke(_app, ["robots", "--trials", "16"])
    assert "-0.50..1.00" in table.output


def test_robots_add_refuses_a_bad_file_a_builtin_name_and_an_unreachable_explicit_server(
        no_service: Path, tmp_path: Path) -> None:
    bad = _profile_file(tmp_path, DIFF_DRIVE | {"limits": {"vx": [0.2, 1.0], "vy": 0, "vyaw": 1}}, "bad.yaml")
    out = runner.invoke(_app, ["robots", "add", str(bad)])
    assert "bad.yaml: profile field 'limits.vx' min must be <= 0" in str(out.exception)
    go2 = _profile_file(tmp_path, DIFF_DRIVE | {"name": "go2"}, "go2.yaml")
    assert "robot 'go2' is built in" in str(runner.invoke(_app, ["robots", "add", str(go2)]).exception)
    dead = f"http://127.0.0.1:{free_port()}"
    out = runner.invoke(_app, ["robots", "add", str(_profile_file(tmp_path, DIFF_DRIVE)), "--server", dead])
    assert f"cannot reach the service at {dead}" in str(out.exception)
    assert not no_service.exists()  # nothing was stored by any refused call


@pytest.fixture(scope="module")
def service(ray_session: None, mlflow_uri: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    import uvicorn

    from server.app import create_app
    from server.settings import Settings

    port = free_port()
    settings = Settings(data_dir=tmp_path_factory.mktemp("service"), mlflow_uri=mlflow_uri, port=port,
                        api_token=None)
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.2)
    yield url
    app.state.dispatcher.stop(kill_running=True)
    server.should_exit = True
    thread.join(timeout=20)


def test_robots_add_registers_the_robot_with_a_running_service(service: str, tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CENAV_ROBOTS_DIR", str(tmp_path / "robots"))
    doc = DIFF_DRIVE | {"name": "diffcli"}
    out = runner.invoke(_app, ["robots", "add", str(_profile_file(tmp_path, doc)), "--server", service, "--json"])
    assert out.exit_code == 0, out.output
    assert json.loads(out.output)["where"] == "service"
    robots = {r["name"]: r for r in httpx.get(f"{service}/api/robots", timeout=30).json()["items"]}
    assert robots["diffcli"]["limits"] == {"vx": [-0.5, 1.0], "vy": 0.0, "vyaw": 1.0}
    assert robots["go2"]["limits"] == {"vx": 1.5, "vy": 1.0, "vyaw": 1.57}  # scalars stay scalars
    assert not (tmp_path / "robots").exists()
    bad = _profile_file(tmp_path, doc | {"limits": {"vx": 1.0, "vy": -1, "vyaw": 1}}, "bad.yaml")
    refused = runner.invoke(_app, ["robots", "add", str(bad), "--server", service])
    assert "profile field 'limits.vy' must be >= 0" in str(refused.exception)


def _wait(service: str, job_id: str, timeout_s: float) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        job = httpx.get(f"{service}/api/jobs/{job_id}", timeout=30).json()
        if job["state"] in ("succeeded", "failed", "cancelled"):
            return job
        assert time.monotonic() < deadline, f"job {job_id} still {job['state']} after {timeout_s} s"
        time.sleep(1.0)


@pytest.mark.slow  # ~1-2 min: the adapt job builds its 16 training forests and validates on `quick`
def test_a_differential_drive_robot_added_by_post_adapts_and_evaluates_within_its_limits(service: str) -> None:
    """The issue's acceptance check: POST the profile, adapt on it (3 s budget; the spec
    allows less than a minute), evaluate the result: achieved vy is 0, vx in [-0.5, 1.0]."""
    posted = httpx.post(f"{service}/api/robots", json=DIFF_DRIVE, timeout=60)
    assert posted.status_code == 201, posted.text
    assert posted.json()["limits"] == {"vx": [-0.5, 1.0], "vy": 0.0, "vyaw": 1.0}
    adapt = httpx.post(f"{service}/api/jobs", timeout=30, json={"kind": "adapt", "spec": {
        "robot": "diffdrive", "variant": "pure-rl", "minutes": 0.05, "num_envs": 16}})
    assert adapt.status_code == 201, adapt.text
    job = _wait(service, adapt.json()["id"], 400)
    assert job["state"] == "succeeded", job.get("error")

    evaluate = httpx.post(f"{service}/api/jobs", timeout=30, json={"kind": "evaluate", "spec": {
        "robot": "diffdrive", "policy": job["id"], "suite": "smoke"}})
    assert evaluate.status_code == 201, evaluate.text
    ev = _wait(service, evaluate.json()["id"], 300)
    assert ev["state"] == "succeeded", ev.get("error")
    files = httpx.get(f"{service}/api/jobs/{ev['id']}/artifacts", timeout=30).json()["artifacts"]
    path = next(f["path"] for f in files if f["path"].endswith("report.json"))
    report = httpx.get(f"{service}/api/jobs/{ev['id']}/artifacts/{path}", timeout=30)
    assert report.status_code == 200, report.text
    achieved = report.json()["achieved_velocity"]
    assert achieved["vy"] == [0.0, 0.0]
    assert -0.5 <= achieved["vx"][0] <= achieved["vx"][1] <= 1.0
    assert achieved["vx"][1] > 0.0  # the robot moved


def test_adding_a_robot_wider_than_the_paper_suites_pairs_warns(no_service: Path, tmp_path: Path) -> None:
    out = runner.invoke(_app, ["robots", "add", str(_profile_file(tmp_path, DIFF_DRIVE | {"radius": 0.45})), "--json"])
    assert out.exit_code == 0, out.output
    said = json.loads(out.output)["warning"]
    assert said.startswith("robot radius 0.45 m is wider than the 0.35 m disc the paper suite's pairs"), said
