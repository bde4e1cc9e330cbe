"""Decision point (paper Fig. 4): v_ref of a flow expert has two clusters, regression one."""

from __future__ import annotations

import pytest
import torch
from tiny_experts import train_tiny

from cenav.viz.decision_point import (
    DecisionPointParams,
    body_state,
    decision_point,
    decision_point_starts,
    decision_point_world,
    two_means,
)

FAST = DecisionPointParams(num_robots=40, steps=40, samples_per_robot=10)


@pytest.fixture(scope="module")
def experts() -> dict[str, torch.nn.Module]:
    torch.set_num_threads(1)
    return {"velflow": train_tiny("velflow"), "regression": train_tiny("regression")}


def test_two_means_separates_two_blobs_and_weighs_them() -> None:
    g = torch.Generator().manual_seed(0)
    a = torch.tensor([1.0, 0.8, 0.8]) + 0.05 * torch.randn(300, 3, generator=g)
    b = torch.tensor([1.0, -0.8, -0.8]) + 0.05 * torch.randn(100, 3, generator=g)
    labels, centres, sep = two_means(torch.cat([a, b]))
    assert (labels[:300] == 0).all() and (labels[300:] == 1).all()  # cluster 0 turns left
    assert torch.allclose(centres[0], torch.tensor([1.0, 0.8, 0.8]), atol=0.05)
    assert sep > 10.0


def test_two_means_of_one_blob_is_not_separated() -> None:
    x = torch.tensor([1.0, 0.0, 0.0]) + 0.1 * torch.randn(400, 3, generator=torch.Generator().manual_seed(1))
    assert two_means(x)[2] < 3.0


def test_body_state_points_at_the_goal_in_the_body_frame() -> None:
    pose = torch.tensor([[1.0, 1.0, torch.pi / 2]])
    s = body_state(pose, torch.tensor([[0.5, 0.0, 0.1]]), torch.tensor([[1.0, 3.0]]))
    torch.testing.assert_close(s, torch.tensor([[1.0, 0.0, 0.0, 0.5, 0.0, 0.1, 2.0]]), atol=1e-6, rtol=0)


def test_robots_start_in_front_of_the_obstacle_facing_the_goal() -> None:
    p = DecisionPointParams()
    start, yaw, goal = decision_point_starts(p)
    world = decision_point_world(p)
    assert start.shape == (100, 2) and (yaw == 0).all()
    assert not world.collides(start, 0.2, torch.zeros(100, dtype=torch.long)).any()
    # the straight line to the goal crosses the obstacle: every robot has to decide
    assert (start[:, 1] - p.obstacle[1]).abs().max() < p.obstacle[3]
    assert torch.allclose(goal[:, 1], torch.full((100,), p.obstacle[1]))


def test_velflow_proposals_form_two_clusters_and_the_refiner_keeps_both(experts) -> None:
    flow = experts["velflow"]
    refiner = lambda scan, state: flow.sample(scan, state, 1)[:, 0]  # noqa: E731
    dp = decision_point(flow.sample, refiner, FAST)
    assert dp.v_ref.shape == (40 * 10, 3) and dp.poses.shape == (40, 41, 3)
    assert dp.separation > 3.0
    assert 0.2 < dp.weights[0] < 0.8
    assert dp.centres[0, 1] > 0.4 and dp.centres[1, 1] < -0.4  # left and right detours
    assert dp.v_final is not None and set(dp.v_final_labels.tolist()) == {0, 1}


def test_regression_proposals_collapse_to_one_blob(experts) -> None:
    dp = decision_point(experts["regression"].sample, None, FAST)
    # the MSE optimum averages the modes: vy near 0 instead of +-0.8
    assert abs(float(dp.v_ref[:, 1].mean())) < 0.3
    assert abs(dp.centres[0, 1] - dp.centres[1, 1]) < 0.4
    assert dp.v_final is None


def test_cluster_centres_print_with_two_decimals() -> None:
    import numpy as np

    from cenav.viz.decision_point import format_centres

    centres = np.array([[0.6299999952316284, 0.05, 0.151], [1.05, -0.0149, -0.18]], np.float32)
    assert format_centres(centres) == "left (+0.63, +0.05, +0.15), right (+1.05, -0.01, -0.18)"


def test_the_two_velocity_panels_lie_beside_the_world_and_never_overlap() -> None:
    import numpy as np

    from cenav.models.expert import action_scale
    from cenav.viz.decision_point import panel_bounds, velocity_panel_origins

    limits = action_scale().numpy()
    ref, final = velocity_panel_origins((14.0, 10.0), limits)
    (lo_r, hi_r), (lo_f, hi_f) = panel_bounds(ref, limits), panel_bounds(final, limits)
    overlap = np.minimum(hi_r, hi_f) - np.maximum(lo_r, lo_f)
    assert (overlap < 0).any()  # disjoint boxes: separated along at least one axis
    assert lo_r[0] > 14.0 and lo_f[0] > 14.0  # right of the world
    assert lo_r[2] >= 0.0 and lo_f[2] >= 0.0  # above the floor


def test_the_framing_camera_sees_every_corner_of_the_box() -> None:
    import itertools
    import math

    import numpy as np

    from cenav.viz.decision_point import frame_camera

    lo, hi, fov = np.array([0.0, -3.0, 0.0]), np.array([22.0, 13.0, 8.0]), math.radians(75.0)
    position, look_at = frame_camera(lo, hi, fov)
    axis = (look_at - position) / np.linalg.norm(look_at - position)
    for corner in itertools.product(*zip(lo, hi, strict=True)):
        ray = np.asarray(corner) - position
        angle = math.acos(float(ray @ axis) / float(np.linalg.norm(ray)))
        assert angle < fov / 2
    assert position[2] > hi[2]  # looks down at the scene
