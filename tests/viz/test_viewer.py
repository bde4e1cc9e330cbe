"""The viewer: scene nodes for worlds, rollouts and the decision point; playback is cheap."""

from __future__ import annotations

import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import torch
from tiny_experts import MODES

from cenav.viz.decision_point import DecisionPointParams, decision_point_world
from cenav.viz.rollouts import RolloutSet
from cenav.viz.viewer import ViewerConfig, start_viewer


class TwoModeSampler:
    """Stand-in expert with two modes that steers toward the goal (no training needed)."""

    def sample(self, scan: torch.Tensor, state: torch.Tensor, n: int = 1) -> torch.Tensor:
        mode = torch.randint(0, 2, (scan.shape[0], n))
        v = MODES[mode].clone()
        v[..., 2] += 0.3 * torch.atan2(state[:, 1], state[:, 0])[:, None]
        return v + 0.05 * torch.randn_like(v)


def big_rollouts(n: int = 100, t: int = 600) -> RolloutSet:
    """100 robots x 600 steps (60 s at 0.1 s): the size the viewer must stream."""
    s = np.linspace(0.0, 1.0, t, dtype=np.float32)
    poses = np.zeros((n, t, 3), np.float32)
    poses[..., 0] = 1.0 + 11.0 * s
    poses[..., 1] = np.linspace(1.0, 9.0, n, dtype=np.float32)[:, None]
    outcomes = (np.arange(n) % 3 + 1).astype(np.int8)
    return RolloutSet(decision_point_world(), poses, np.full(n, t), outcomes, poses[:, -1, :2].copy(),
                      np.zeros(n, np.int64), np.zeros(n, np.int64))


@pytest.fixture
def viewer(free_port: int, tmp_path: Path):
    big_rollouts().save(tmp_path / "runs" / "job-7")
    cfg = ViewerConfig(
        runs_root=tmp_path / "runs",
        experts={"two-mode": TwoModeSampler()},
        refiner=lambda scan, state: TwoModeSampler().sample(scan, state, 1)[:, 0],
        decision=DecisionPointParams(num_robots=30, steps=30, samples_per_robot=10),
    )
    v = start_viewer(port=free_port, config=cfg)
    yield v
    v.stop()


def test_viewer_serves_its_web_client_on_its_own_port(viewer) -> None:
    with urllib.request.urlopen(viewer.url, timeout=10) as resp:
        assert resp.status == 200
        assert b"<html" in resp.read(2000).lower()


def test_a_100_robot_60_s_rollout_set_is_sent_as_a_few_nodes_and_plays_cheaply(viewer) -> None:
    rs = big_rollouts()
    t0 = time.perf_counter()
    viewer.show_rollouts(rs)
    build_s = time.perf_counter() - t0
    names = set(viewer.node_names())
    assert {"/world/floor", "/world/obstacles", "/rollout/paths", "/rollout/robots", "/rollout/rays", "/rollout/goals"} <= names
    assert len([n for n in names if n.startswith("/rollout/")]) == 4  # not one node per robot
    t0 = time.perf_counter()
    for step in range(0, 600, 30):
        viewer._step.value = step
        viewer._render_step(step)
    frame_s = (time.perf_counter() - t0) / 20
    robots = viewer.server.scene._handle_from_node_name["/rollout/robots"]
    np.testing.assert_allclose(robots.batched_positions[:, :2], rs.pose_at(570)[:, :2], atol=1e-5)
    assert build_s < 5.0 and frame_s < 0.2


def test_picking_a_run_in_the_gui_loads_its_rollouts(viewer) -> None:
    assert "job-7" in viewer._run.options
    viewer._run.value = "job-7"
    deadline = time.time() + 10
    while "/rollout/paths" not in viewer.node_names() and time.time() < deadline:
        time.sleep(0.05)
    assert "/rollout/paths" in viewer.node_names()


def test_decision_point_view_shows_both_clouds_and_the_weights(viewer) -> None:
    dp = viewer.show_decision_point("two-mode")
    names = set(viewer.node_names())
    assert {"/decision/paths", "/decision/v_ref/points", "/decision/v_final/points"} <= names
    assert not any(n.startswith("/rollout/") for n in names)
    assert "weights" in viewer._dp_text.content and f"{dp.weights[0]:.2f}" in viewer._dp_text.content


def test_decision_point_camera_frames_both_clouds_drawn_apart(viewer) -> None:
    import math

    dp = viewer.show_decision_point("two-mode")
    scene = viewer.server.scene._handle_from_node_name
    clouds = {}
    for name in ("/decision/v_ref/points", "/decision/v_final/points"):
        handle = scene[name]
        clouds[name] = np.asarray(handle.points, np.float64) + np.asarray(handle.position, np.float64)
    ref, final = clouds.values()
    assert ref.min(0)[1] > final.max(0)[1] or final.min(0)[1] > ref.max(0)[1]  # apart in y
    position, look_at = viewer.decision_camera
    np.testing.assert_allclose(viewer.server.initial_camera.look_at, look_at)
    np.testing.assert_allclose(viewer.server.initial_camera.position, position)
    axis = (look_at - position) / np.linalg.norm(look_at - position)
    fov = viewer.server.initial_camera.fov
    xy = dp.poses[:, :, :2].reshape(-1, 2).astype(np.float64)
    paths = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)  # the robots' paths on the floor
    for p in np.concatenate([ref, final, paths]):
        ray = p - position
        assert math.acos(float(ray @ axis) / float(np.linalg.norm(ray))) < fov / 2
    import re

    centres = viewer._dp_text.content.split("centres (vx, vy, vyaw): ")[1]
    numbers = re.findall(r"[+-]?\d+\.\d+", centres)
    assert len(numbers) == 6 and all(re.fullmatch(r"[+-]\d+\.\d\d", n) for n in numbers)  # not float32 noise


def test_placing_a_robot_shows_its_v_ref_distribution(viewer) -> None:
    viewer.show_decision_point("two-mode")
    v = viewer.show_v_ref_at(np.array([5.0, 5.0]), 0.0, samples=200)
    assert v.shape == (200, 3)
    assert "/place/v_ref/points" in viewer.node_names()


def in_view(points: np.ndarray, camera: tuple[np.ndarray, np.ndarray], fov: float) -> bool:
    """Every point (M, 3) inside the camera's view cone of half-angle fov / 2."""
    position, look_at = camera
    axis = (look_at - position) / np.linalg.norm(look_at - position)
    rays = np.asarray(points, np.float64) - position
    cos = rays @ axis / np.linalg.norm(rays, axis=1)
    return bool((np.arccos(np.clip(cos, -1.0, 1.0)) < fov / 2).all())


def on_floor(xy: np.ndarray) -> np.ndarray:
    return np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)


def initial_camera(viewer) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) [m] of the camera a browser opening the viewer gets."""
    camera = viewer.server.initial_camera
    return np.asarray(camera.position, np.float64), np.asarray(camera.look_at, np.float64)


def test_showing_a_run_frames_its_world_and_picking_an_episode_frames_its_path(viewer) -> None:
    rs = big_rollouts()
    viewer.show_rollouts(rs)
    fov = viewer.server.initial_camera.fov
    world = initial_camera(viewer)
    ex, ey = (float(v) for v in rs.world.extent[0])
    corners = on_floor(np.array([[0, 0], [ex, 0], [0, ey], [ex, ey]], np.float64))
    paths = on_floor(rs.poses[:, :, :2].reshape(-1, 2))  # every step is valid in big_rollouts
    assert in_view(np.concatenate([corners, paths, on_floor(rs.goals)]), world, fov)
    viewer._episode.value = 7
    episode = initial_camera(viewer)
    assert in_view(on_floor(np.concatenate([rs.poses[7, :, :2], rs.goals[7:8]])), episode, fov)
    assert np.linalg.norm(episode[0] - episode[1]) < np.linalg.norm(world[0] - world[1])  # closer in
    assert abs(episode[1][1] - rs.poses[7, 0, 1]) < 1e-3  # centred on that robot's path
    np.testing.assert_allclose(viewer.camera[0], episode[0])


def test_a_failed_load_clears_the_previous_run_and_its_level_list(viewer, tmp_path: Path) -> None:
    viewer.open_run("job-7")
    assert "/rollout/paths" in viewer.node_names() and "/world/obstacles" in viewer.node_names()
    broken = tmp_path / "runs" / "job-8"
    broken.mkdir()
    np.savez(broken / "trajectories.npz", trajectories=np.zeros((1, 2, 3), np.float16), steps=np.ones(1),
             outcome=np.ones(1, np.int8), level=np.zeros(1, np.int64))
    (broken / "report.json").write_text('{"suite": "user:world.json", "robot": "go2"}')  # its world file is missing
    assert viewer.open_run("job-8") == "job-8"
    assert viewer._info.content.startswith("error: ") and "world.json" in viewer._info.content
    assert not [n for n in viewer.node_names() if n.startswith(("/rollout", "/world"))]
    assert viewer._level.options == ("(none)",) and viewer._rollouts is None
    viewer._level.value = "(none)"  # picking it changes nothing
    viewer._render_step(3)
    assert viewer._step.max == 1  # the old run's steps are gone from the slider too


def test_a_damaged_rollouts_file_is_named_as_such_not_with_numpys_pickle_advice(viewer, tmp_path: Path) -> None:
    damaged = tmp_path / "runs" / "job-9"
    damaged.mkdir()
    (damaged / "trajectories.npz").write_bytes(b"not an npz at all")
    assert viewer.open_run("job-9") == "job-9"
    assert "not a readable rollouts file" in viewer._info.content, viewer._info.content
    assert "pickle" not in viewer._info.content


def test_the_decision_point_expert_defaults_to_ge_velflow(viewer) -> None:
    sources = list(viewer._expert_sources())
    assert sources[:2] == ["ge-velflow", "ge-diffusion"] and "ge-regression" not in sources
    assert "ge-velflow-dagger" in sources  # listed, after the paper's expert
    assert viewer._expert.value == "ge-velflow"


def test_a_user_world_run_opens_with_its_world_and_its_robot_by_name(free_port: int, user_world_run: Path) -> None:
    jobs = user_world_run.parent.parent
    v = start_viewer(port=free_port, config=ViewerConfig(runs_root=jobs))
    try:
        assert v.open_run("j-user") == "j-user/out"
        assert v._info.content.startswith("robot **myjson** — **2 episodes** in world 0")
        assert {"/rollout/paths", "/rollout/robots", "/world/obstacles"} <= set(v.node_names())
        assert v._level.options == ("0 (N_o=1)",)
        v.show_rollouts(v._rollouts, 0)  # what picking a level does: the robot stays named
        assert v._info.content.startswith("robot **myjson** — **2 episodes** in world 0")
    finally:
        v.stop()
