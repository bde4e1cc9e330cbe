"""Scene arrays: boxes, paths, robots and rays match the world they draw."""

from __future__ import annotations

import numpy as np
import torch

from cenav.eval.outcome import Outcome
from cenav.viz.decision_point import decision_point_world
from cenav.viz.scene import (
    box_instances,
    outcome_colors,
    ray_segments,
    trajectory_segments,
    unit_box_mesh,
    yaw_quaternions,
)


def test_box_instances_scale_the_unit_cube_to_each_valid_box() -> None:
    boxes = np.array([[1.0, 2.0, 0.3, 0.1, 0.5], [5.0, 5.0, 1.0, 1.0, 0.0], [0, 0, 0, 0, 0]], np.float32)
    valid = np.array([True, True, False])
    pos, wxyz, scales = box_instances(boxes, valid, height=0.8)
    assert pos.shape == (2, 3) and wxyz.shape == (2, 4)
    np.testing.assert_allclose(pos[0], [1.0, 2.0, 0.4])
    np.testing.assert_allclose(scales[0], [0.6, 0.2, 0.8])
    # rotating the unit cube's +x face centre by the quaternion gives the box's yaw direction
    w, _, _, z = wxyz[0]
    assert np.isclose(2 * np.arctan2(z, w), 0.5)
    v, f = unit_box_mesh()
    assert v.shape == (8, 3) and f.shape == (12, 3) and f.max() == 7


def test_box_faces_point_outwards() -> None:
    v, f = unit_box_mesh()
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centre = tri.mean(1)
    assert (np.einsum("ij,ij->i", normal, centre) > 0).all()


def test_trajectory_segments_stop_at_each_episode_length() -> None:
    poses = np.zeros((3, 10, 3), np.float32)
    poses[..., 0] = np.arange(10)
    lengths = np.array([10, 4, 1])
    seg, owner = trajectory_segments(poses, lengths, z=0.1)
    assert seg.shape == (9 + 3 + 0, 2, 3)
    np.testing.assert_array_equal(np.bincount(owner, minlength=3), [9, 3, 0])
    assert np.all(seg[..., 2] == np.float32(0.1))
    last_of_second = seg[owner == 1][-1]
    np.testing.assert_allclose(last_of_second[:, 0], [2.0, 3.0])


def test_rays_end_where_the_scan_says() -> None:
    world = decision_point_world()
    pose = torch.tensor([[4.0, 5.0, 0.3]])
    scan = world.scan(pose[:, :2], pose[:, 2], torch.tensor([0]))
    seg = ray_segments(pose[0].numpy(), scan[0].numpy(), z=0.0)
    length = np.linalg.norm(seg[:, 1, :2] - seg[:, 0, :2], axis=1)
    np.testing.assert_allclose(length, scan[0].numpy(), atol=1e-5)
    # ray 0 points along the heading
    d0 = seg[0, 1, :2] - seg[0, 0, :2]
    assert np.isclose(np.arctan2(d0[1], d0[0]), 0.3, atol=1e-5)


def test_outcomes_are_coloured_green_red_orange() -> None:
    c = outcome_colors(np.array([Outcome.SUCCESS, Outcome.COLLISION, Outcome.TIMEOUT]))
    assert c[0][1] > c[0][0] and c[1][0] > c[1][1] and c[2][0] > c[2][2]
    assert yaw_quaternions(np.zeros(2)).tolist() == [[1, 0, 0, 0], [1, 0, 0, 0]]


def test_view_bounds_grow_the_points_bounding_box_by_the_margin() -> None:
    from cenav.viz.scene import view_bounds

    lo, hi = view_bounds(np.array([[1.0, 2.0], [4.0, -1.0], [3.0, 5.0]]), margin=0.5, height=0.8)
    np.testing.assert_allclose(lo, [0.5, -1.5, 0.0])
    np.testing.assert_allclose(hi, [4.5, 5.5, 0.8])
