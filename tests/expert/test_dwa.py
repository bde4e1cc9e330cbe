"""Batched DWA expert (paper §3.3.1, Table tab:dwa_params)."""

from __future__ import annotations

import math

import numpy as np
import torch

from cenav.embodiments.ideal import IdealPlant
from cenav.embodiments.plant import VelocityLimits
from cenav.expert.dwa import DWAParams, DWAPlanner, DWAPolicy, dynamic_window, rollout
from cenav.sim.nav_sim import NavSim
from cenav.sim.observation import Observation
from cenav.world.forest import obstacle_forest
from cenav.world.walls import boundary_walls
from cenav.world.world import World


def _world(size: float, obstacles: list[list[float]]) -> World:
    boxes = np.concatenate([np.asarray(obstacles, dtype=np.float32).reshape(-1, 5), boundary_walls(size, size)])
    b = torch.from_numpy(boxes)[None]
    return World(b, torch.ones(b.shape[:2], dtype=torch.bool), torch.full((1, 2), size))


def _obs(world: World, pose: torch.Tensor, goal: torch.Tensor, velocity: torch.Tensor, widx: torch.Tensor) -> Observation:
    E = pose.shape[0]
    return Observation(
        scan=torch.zeros(E, 144), state=torch.zeros(E, 7), pose=pose, goal=goal,
        velocity=velocity, world=world, world_idx=widx,
    )


def test_default_grid_is_seven_per_axis_consistent_with_the_resolutions() -> None:
    p = DWAParams()
    assert (p.num_linear_samples, p.num_yaw_samples, p.num_candidates, p.num_steps) == (7, 7, 343, 10)
    cand = dynamic_window(torch.tensor([[1.0, 0.0, 0.0]]), p)
    vx = cand[0, :, 0].unique()
    assert torch.allclose(vx.diff(), torch.full_like(vx.diff(), 0.65 / 6), atol=1e-5)  # ~v_resolution
    assert float(vx.min()) == np.float32(0.5) and float(vx.max()) == np.float32(1.15)  # -5.0 / +1.5 m/s^2


def test_window_respects_robot_limits_and_kinematic_constraints() -> None:
    lim = VelocityLimits(vx=0.8, vy=0.3, vyaw=1.0)
    cand = dynamic_window(torch.tensor([[0.8, -0.3, 1.0], [0.0, 0.0, 0.0]]), DWAParams(), lim)
    assert float(cand[..., 0].abs().max()) <= 0.8 + 1e-6
    assert float(cand[..., 1].abs().max()) <= 0.3 + 1e-6
    assert float(cand[..., 2].abs().max()) <= 1.0 + 1e-6
    # at rest, speeding up either way is bounded by max_accel * dt = 0.15 m/s
    assert torch.allclose(cand[1, :, 0].abs().max(), torch.tensor(0.15))


# A differential-drive base: reverses at 0.5 m/s, drives at 1.0 m/s, cannot strafe.
DIFF_DRIVE = VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=(-1.0, 1.0))


def test_window_stays_inside_an_asymmetric_range_and_collapses_an_absent_axis() -> None:
    velocity = torch.tensor([[-0.45, 0.0, 0.0], [1.0, 0.0, 0.95], [0.0, 0.0, 0.0]])
    cand = dynamic_window(velocity, DWAParams(), DIFF_DRIVE)
    assert bool((cand[..., 1] == 0).all())  # no lateral candidate at all
    assert float(cand[..., 0].min()) == np.float32(-0.5)  # reversing reaches -0.5, not -0.6
    assert float(cand[..., 0].max()) == np.float32(1.0)  # driving stops at 1.0, not 1.15
    assert float(cand[..., 2].min()) >= -1.0 - 1e-6 and float(cand[..., 2].max()) <= 1.0 + 1e-6
    # the window is still the dynamic one: from -0.45 m/s it brakes to 0 in 0.09 s and
    # speeds up for the last 0.01 s: vx <= 1.5 * 0.01 = 0.015 m/s
    torch.testing.assert_close(cand[0, :, 0].max(), torch.tensor(0.015))


def test_dwa_drives_a_differential_drive_base_to_a_goal_behind_it_without_strafing() -> None:
    world = _world(12.0, [])
    sim = NavSim(world, IdealPlant(2, limits=DIFF_DRIVE))
    start = torch.tensor([[6.0, 6.0], [2.0, 2.0]])
    goal = torch.tensor([[6.0, 10.0], [9.0, 2.0]])
    obs = sim.reset(start, torch.tensor([-math.pi / 2, math.pi]), goal, torch.zeros(2, dtype=torch.long))
    policy = DWAPolicy(limits=DIFF_DRIVE)
    reached = torch.zeros(2, dtype=torch.bool)
    for _ in range(300):  # 30 s: a half turn at <= 1 rad/s, then <= 7 m at <= 1 m/s
        cmd = policy.act(obs)
        assert bool((cmd[:, 1] == 0).all()) and float(cmd[:, 0].max()) <= 1.0
        assert float(cmd[:, 0].min()) >= -0.5
        res = sim.step(cmd)
        obs = res.obs
        reached |= res.reached
        if bool(reached.all()):
            break
    assert bool(reached.all())


def test_rollout_of_a_pure_forward_command_is_a_straight_line() -> None:
    pose = torch.tensor([[1.0, 2.0, math.pi / 2]])
    traj = rollout(pose, torch.tensor([[[1.0, 0.0, 0.0]]]), dt=0.1, steps=10)
    assert torch.allclose(traj[0, 0, -1], torch.tensor([1.0, 3.0, math.pi / 2]), atol=1e-5)


def test_dwa_keeps_both_the_left_and_the_right_detour_around_a_centred_obstacle() -> None:
    world = _world(10.0, [[5.0, 5.0, 0.3, 0.3, 0.0]])
    obs = _obs(
        world, torch.tensor([[3.2, 5.0, 0.0]]), torch.tensor([[8.5, 5.0]]),
        torch.tensor([[1.5, 0.0, 0.0]]), torch.zeros(1, dtype=torch.long),
    )
    plan = DWAPlanner().plan(obs)
    kept = plan.candidates[plan.keep]
    assert kept.shape[0] >= 2
    left = (kept[:, 1] > 0) | (kept[:, 2] > 0)
    right = (kept[:, 1] < 0) | (kept[:, 2] < 0)
    # each kept candidate turns one way, and both ways are kept
    assert bool(left.any()) and bool(right.any())
    # straight ahead at full speed (no lateral or yaw motion) runs into the box
    c = plan.candidates[0]
    straight = (c[:, 1].abs() < 1e-6) & (c[:, 2].abs() < 1e-6) & (c[:, 0] > 1.5 - 1e-6)
    assert bool(straight.any())
    assert not bool(plan.admissible[0][straight].any())
    # Score = 1 / (1 + cost) is positive for admissible candidates, 0 for the rest
    assert bool((plan.scores[plan.admissible] > 0).all()) and bool((plan.scores[~plan.admissible] == 0).all())


def test_dwa_never_keeps_a_colliding_candidate_in_random_forests() -> None:
    world = obstacle_forest(2, size=20.0, num_obstacles=500, seed=3)
    g = torch.Generator().manual_seed(0)
    E = 48
    widx = torch.arange(E) % 2
    pos = torch.rand(E, 2, generator=g) * 18 + 1
    free = ~world.collides(pos, 0.25, widx)
    pos, widx = pos[free], widx[free]
    E = pos.shape[0]
    pose = torch.cat([pos, (torch.rand(E, 1, generator=g) - 0.5) * 2 * math.pi], 1)
    vel = (torch.rand(E, 3, generator=g) - 0.5) * torch.tensor([3.0, 3.0, 3.14])
    goal = torch.rand(E, 2, generator=g) * 18 + 1
    p = DWAParams()
    plan = DWAPlanner(p).plan(_obs(world, pose, goal, vel, widx))
    traj = rollout(pose, plan.candidates, p.dt, p.num_steps)  # (E, C, T, 3)
    e, c = plan.keep.nonzero(as_tuple=True)
    assert e.numel() > 0
    pts = traj[e, c, :, :2].reshape(-1, 2)  # every point of every kept rollout
    hit = world.collides(pts, p.robot_radius, widx[e].repeat_interleave(p.num_steps))
    assert not bool(hit.any())
    # the kept set is what the (1 - delta) rule says
    smax = plan.scores.amax(1, keepdim=True)
    assert torch.equal(plan.keep, plan.admissible & (plan.scores >= 0.9 * smax))


def test_dwa_reaches_a_goal_in_an_empty_world() -> None:
    world = _world(12.0, [])
    E = 3
    sim = NavSim(world, IdealPlant(E))
    start = torch.tensor([[1.0, 1.0], [11.0, 6.0], [6.0, 2.0]])
    goal = torch.tensor([[10.0, 10.0], [1.0, 6.0], [6.0, 11.0]])
    obs = sim.reset(start, torch.tensor([math.pi, 0.0, -math.pi / 2]), goal, torch.zeros(E, dtype=torch.long))
    policy = DWAPolicy()
    reached = torch.zeros(E, dtype=torch.bool)
    for _ in range(200):  # 20 s; each goal is <= 13 m away at up to 1.5 m/s
        res = sim.step(policy.act(obs))
        obs = res.obs
        assert not bool(res.collided.any())
        reached |= res.reached
        if bool(reached.all()):
            break
    assert bool(reached.all())
