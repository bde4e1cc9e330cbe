"""The viser viewer page in a real browser: it connects and receives the decision-point scene."""

from __future__ import annotations

import socket
import time

import pytest
import torch

from cenav.viz.decision_point import DecisionPointParams
from cenav.viz.viewer import ViewerConfig, start_viewer

pytestmark = pytest.mark.browser

MODES = torch.tensor([[1.0, 0.8, 0.8], [1.0, -0.8, -0.8]])


class TwoModeSampler:
    """Expert stand-in with a left and a right mode (the trained-VelFlow case is in tests/viz)."""

    def sample(self, scan: torch.Tensor, state: torch.Tensor, n: int = 1) -> torch.Tensor:
        v = MODES[torch.randint(0, 2, (scan.shape[0], n))].clone()
        v[..., 2] += 0.3 * torch.atan2(state[:, 1], state[:, 0])[:, None]
        return v + 0.05 * torch.randn_like(v)


@pytest.mark.slow
def test_viewer_page_connects_and_receives_the_decision_point_scene(browser, screenshots) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    torch.set_num_threads(1)
    cfg = ViewerConfig(experts={"velflow (two-mode stand-in)": TwoModeSampler()},
                       refiner=lambda scan, state: TwoModeSampler().sample(scan, state, 1)[:, 0],
                       decision=DecisionPointParams(steps=60))
    viewer = start_viewer(port=port, config=cfg)
    try:
        viewer.show_decision_point()
        context = browser.new_context(viewport={"width": 1280, "height": 800})
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(viewer.url)
        deadline = time.time() + 30
        while not viewer.server.get_clients() and time.time() < deadline:
            time.sleep(0.1)
        assert len(viewer.server.get_clients()) == 1
        names = set(viewer.node_names())
        assert {"/world/obstacles", "/world/floor", "/decision/paths",
                "/decision/v_ref/points", "/decision/v_final/points"} <= names
        page.wait_for_selector("canvas", timeout=30_000)
        page.wait_for_timeout(2500)
        client = next(iter(viewer.server.get_clients().values()))
        client.camera.position = (10.0, -12.0, 16.0)
        client.camera.look_at = (12.0, 5.0, 0.0)
        page.wait_for_timeout(1500)
        page.screenshot(path=str(screenshots / "viewer-decision-point.png"))
        context.close()
        assert errors == [], errors
    finally:
        viewer.stop()
