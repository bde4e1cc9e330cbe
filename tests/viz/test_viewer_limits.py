"""The viewer draws a robot's (min, max) command range in the v_final panel."""

from __future__ import annotations

import numpy as np
import torch

from cenav.embodiments.plant import VelocityLimits
from cenav.viz.decision_point import VELOCITY_SCALE, DecisionPointParams
from cenav.viz.viewer import ViewerConfig, start_viewer

# A differential-drive base: reverses at 0.5 m/s, drives at 1.0 m/s, cannot strafe.
DIFF_DRIVE = VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=(-1.0, 1.0))


class Forward:
    """Stand-in expert: straight ahead with a little spread."""

    def sample(self, scan: torch.Tensor, state: torch.Tensor, n: int = 1) -> torch.Tensor:
        v = torch.zeros(scan.shape[0], n, 3)
        v[..., 0] = 0.8
        return v + 0.05 * torch.randn_like(v)


def test_the_v_final_panel_shows_the_robot_range_as_a_flat_box_for_an_absent_axis(free_port: int) -> None:
    cfg = ViewerConfig(
        experts={"forward": Forward()},
        refiner=lambda scan, state: DIFF_DRIVE.clip(Forward().sample(scan, state, 1)[:, 0]),
        robot_limits=DIFF_DRIVE,
        decision=DecisionPointParams(num_robots=10, steps=20, samples_per_robot=4),
    )
    viewer = start_viewer(port=free_port, config=cfg)
    try:
        viewer.show_decision_point()
        box = viewer.server.scene._handle_from_node_name["/decision/v_final/range"]
        frame = viewer.server.scene._handle_from_node_name["/decision/v_final/axes"]
        np.testing.assert_allclose(box.dimensions, [1.5 * VELOCITY_SCALE, 0.01, 2.0 * VELOCITY_SCALE], rtol=1e-6)
        # centred on the range's middle, 0.25 m/s forward of the panel's origin
        np.testing.assert_allclose(np.asarray(box.position) - np.asarray(frame.position),
                                   [0.25 * VELOCITY_SCALE, 0.0, 0.0], atol=1e-6)
    finally:
        viewer.stop()
