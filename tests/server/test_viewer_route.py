"""`POST /api/viewer {"run": ID}` (the dashboard's "open in viewer"): token-checked, loads the
job's rollouts and answers the viewer's URL; `GET /viewer` only redirects."""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from cenav.viz.decision_point import decision_point_world
from cenav.viz.rollouts import RolloutSet
from cenav.viz.viewer import start_viewer
from server.app import create_app
from server.settings import Settings


def make_settings(tmp_path: Path, **overrides: object) -> Settings:
    values: dict[str, object] = {"data_dir": tmp_path / "data", "dispatch": False, "api_token": None,
                                 "mlflow_uri": "http://127.0.0.1:9",
                                 "allowed_hosts": ["127.0.0.1", "testserver"]}
    return Settings(**(values | overrides))  # type: ignore[arg-type]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rollouts(n: int = 4, t: int = 20) -> RolloutSet:
    poses = np.zeros((n, t, 3), np.float32)
    poses[..., 0] = np.linspace(1.0, 10.0, t, dtype=np.float32)
    poses[..., 1] = np.linspace(2.0, 8.0, n, dtype=np.float32)[:, None]
    return RolloutSet(decision_point_world(), poses, np.full(n, t), np.ones(n, np.int8), poses[:, -1, :2].copy(),
                      np.zeros(n, np.int64), np.zeros(n, np.int64))


def test_open_in_viewer_loads_the_jobs_rollouts_and_redirects_to_the_viewer(tmp_path: Path) -> None:
    port = _free_port()
    settings = make_settings(tmp_path, api_token="s3cret", viewer_port=port)
    _rollouts().save(settings.jobs_dir / "j-0123456789ab" / "eval")
    viewer = start_viewer(port=port, runs_root=settings.jobs_dir)
    auth = {"Authorization": "Bearer s3cret"}
    try:
        with TestClient(create_app(settings, viewer=viewer)) as client:
            assert "/rollout/paths" not in viewer.node_names()
            # a link (GET) or a request without the token changes nothing
            assert client.get("/viewer", params={"run": "j-0123456789ab"}, follow_redirects=False).status_code == 400
            assert client.post("/api/viewer", json={"run": "j-0123456789ab"}).status_code == 401
            assert viewer._run.value != "j-0123456789ab/eval"
            r = client.post("/api/viewer", json={"run": "j-0123456789ab"}, headers=auth)
            assert r.status_code == 200, r.text
            assert r.json() == {"run": "j-0123456789ab/eval", "url": f"http://127.0.0.1:{port}"}
            assert viewer._run.value == "j-0123456789ab/eval"
            assert "/rollout/paths" in viewer.node_names()
            missing = client.post("/api/viewer", json={"run": "j-ffffffffffff"}, headers=auth)
            assert missing.status_code == 404 and "no rollouts" in missing.json()["detail"]
            bad = client.post("/api/viewer", json={"run": "../../etc"}, headers=auth)
            assert bad.status_code in (404, 422)
            to_viewer = client.get("/viewer", follow_redirects=False)
            assert to_viewer.status_code == 303 and to_viewer.headers["location"] == f"http://127.0.0.1:{port}"
    finally:
        viewer.stop()


def test_open_in_viewer_without_a_viewer_says_so(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path))) as client:
        r = client.post("/api/viewer", json={"run": "j-1"})
        assert r.status_code == 503 and "viewer is not running" in r.json()["detail"]
