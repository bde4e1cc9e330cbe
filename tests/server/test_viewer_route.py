"""`/viewer?run=ID` (the dashboard's "open in viewer"): loads the job's rollouts, then redirects."""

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
    settings = Settings(data_dir=tmp_path / "data", dispatch=False, api_token=None,
                        mlflow_uri="http://127.0.0.1:9", viewer_port=port)
    _rollouts().save(settings.jobs_dir / "j-0123456789ab" / "eval")
    viewer = start_viewer(port=port, runs_root=settings.jobs_dir)
    try:
        with TestClient(create_app(settings, viewer=viewer)) as client:
            assert "/rollout/paths" not in viewer.node_names()
            r = client.get("/viewer", params={"run": "j-0123456789ab"}, follow_redirects=False)
            assert r.status_code == 303 and r.headers["location"] == f"http://127.0.0.1:{port}"
            assert viewer._run.value == "j-0123456789ab/eval"
            assert "/rollout/paths" in viewer.node_names()
            missing = client.get("/viewer", params={"run": "j-ffffffffffff"}, follow_redirects=False)
            assert missing.status_code == 404 and "no rollouts" in missing.json()["detail"]
    finally:
        viewer.stop()


def test_open_in_viewer_without_a_viewer_says_so(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path / "data", dispatch=False, api_token=None, mlflow_uri="http://127.0.0.1:9")
    with TestClient(create_app(settings)) as client:
        r = client.get("/viewer", params={"run": "j-1"}, follow_redirects=False)
        assert r.status_code == 503 and "viewer is not running" in r.json()["detail"]
