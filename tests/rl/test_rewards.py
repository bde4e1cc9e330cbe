"""Every term of Table tab:reward_function_detailed on hand-worked examples."""

import math

import pytest
import torch

from cenav.rl.rewards import (
    RewardInputs,
    RewardWeights,
    compute_rewards,
    forward_clearance_weight,
    p_collision,
    p_linear_smooth,
    p_stability,
    p_yaw_smooth,
    r_checkpoint,
    r_distance,
    r_goal,
    r_heading,
    r_safety,
)


def test_distance_reward_normalises_progress_by_max_step():
    r = r_distance(torch.tensor([5.0, 5.0]), torch.tensor([4.9, 5.05]), dt=0.1, v_max=1.0)
    torch.testing.assert_close(r, torch.tensor([1.0, -0.5]))


def test_checkpoint_reward_pays_progress_every_500_steps_and_resets_reference():
    dist = torch.tensor([7.0, 7.0])
    ref = torch.tensor([10.0, 10.0])
    steps = torch.tensor([500, 499])
    r, new_ref = r_checkpoint(dist, ref, steps, period=500)
    torch.testing.assert_close(r, torch.tensor([3.0, 0.0]))
    torch.testing.assert_close(new_ref, torch.tensor([7.0, 10.0]))


def test_heading_reward_is_alignment_times_forward_clearance():
    scan = torch.full((3, 144), 4.0)
    scan[2, 0] = 0.5  # obstacle 0.5 m dead ahead -> w = 0.5
    w = forward_clearance_weight(scan, clearance_distance=1.0)
    torch.testing.assert_close(w, torch.tensor([1.0, 1.0, 0.5]))
    vel = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    goal = torch.tensor([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    torch.testing.assert_close(r_heading(vel, goal, w), torch.tensor([1.0, 0.0, 0.5]))
    # standing still: heading fades out
    slow = r_heading(torch.tensor([[0.05, 0.0]]), torch.tensor([[1.0, 0.0]]), torch.ones(1))
    torch.testing.assert_close(slow, torch.tensor([0.5]))


def test_forward_clearance_ignores_rays_behind_the_robot():
    scan = torch.full((1, 144), 4.0)
    scan[0, 72] = 0.1  # directly behind
    assert float(forward_clearance_weight(scan)) == 1.0
    scan[0, 143] = 0.2  # 2.5 deg right of ahead
    assert float(forward_clearance_weight(scan)) == pytest.approx(0.2)


def test_goal_reward_is_fifty_times_initial_distance_on_success():
    r = r_goal(torch.tensor([True, False]), torch.tensor([12.0, 12.0]))
    torch.testing.assert_close(r, torch.tensor([600.0, 0.0]))


def test_smoothness_penalties_square_velocity_changes():
    p = p_linear_smooth(torch.tensor([[1.0, 0.5]]), torch.tensor([[0.0, 0.0]]))
    torch.testing.assert_close(p, torch.tensor([1.25]))
    torch.testing.assert_close(p_yaw_smooth(torch.tensor([0.3]), torch.tensor([-0.2])), torch.tensor([0.25]))


def test_stability_penalty_only_counts_tilt_beyond_thresholds():
    tilt = torch.tensor([[0.1, -0.1], [0.4, -0.5]])
    p = p_stability(tilt, roll_threshold=0.2, pitch_threshold=0.3)
    torch.testing.assert_close(p, torch.tensor([0.0, 0.2**2 + 0.2**2]))


def test_safety_reward_is_mean_log_lidar():
    scan = torch.tensor([[1.0, math.e, math.e**2, 0.0]])
    # the zero ray is clamped to 0.05 m
    expected = (0 + 1 + 2 + math.log(0.05)) / 4
    assert float(r_safety(scan)) == pytest.approx(expected, abs=1e-6)


def test_collision_penalty_is_fifty():
    torch.testing.assert_close(p_collision(torch.tensor([True, False])), torch.tensor([50.0, 0.0]))


def test_total_reward_is_weighted_sum_of_terms():
    e = 2
    inputs = RewardInputs(
        dist_prev=torch.tensor([5.0, 1.0]), dist=torch.tensor([4.9, 0.9]),
        initial_dist=torch.tensor([10.0, 10.0]), checkpoint_dist=torch.tensor([10.0, 10.0]),
        episode_step=torch.tensor([1, 2]), velocity=torch.tensor([[1.0, 0.0, 0.5], [1.0, 0.0, 0.0]]),
        prev_velocity=torch.zeros(e, 3), goal_dir=torch.tensor([[1.0, 0.0], [1.0, 0.0]]),
        scan=torch.full((e, 144), 4.0), tilt=torch.zeros(e, 2),
        collided=torch.tensor([False, True]), reached=torch.tensor([True, False]),
    )
    terms, total, _ = compute_rewards(inputs, dt=0.1, v_max=1.0, roll_threshold=0.3, pitch_threshold=0.3)
    assert set(terms) == set(RewardWeights().as_dict())
    torch.testing.assert_close(total, torch.stack(list(terms.values())).sum(0))
    torch.testing.assert_close(terms["goal"], torch.tensor([500.0, 0.0]))
    torch.testing.assert_close(terms["collision"], torch.tensor([0.0, -50.0]))
    torch.testing.assert_close(terms["linear_smooth"], torch.tensor([-0.5, -0.5]))
    torch.testing.assert_close(terms["yaw_smooth"], torch.tensor([-0.0025, 0.0]))
    torch.testing.assert_close(terms["safety"], torch.full((2,), math.log(4.0)))


def test_navrl_reward_terms_on_hand_worked_step():
    from cenav.embodiments.ideal import IdealPlant
    from cenav.rl.navrl import navrl_reward_fn

    fn = navrl_reward_fn(IdealPlant(1))  # v_max = 1.5 m/s
    inputs = RewardInputs(
        dist_prev=torch.tensor([5.0]), dist=torch.tensor([4.9]), initial_dist=torch.tensor([10.0]),
        checkpoint_dist=torch.tensor([10.0]), episode_step=torch.tensor([1]),
        velocity=torch.tensor([[1.5, 0.0, 0.0]]), prev_velocity=torch.tensor([[0.0, 0.0, 0.0]]),
        goal_dir=torch.tensor([[0.6, 0.8]]), scan=torch.full((1, 144), 1.0), tilt=torch.zeros(1, 2),
        collided=torch.tensor([False]), reached=torch.tensor([False]),
    )
    terms, total, _ = fn(inputs)
    torch.testing.assert_close(terms["velocity"], torch.tensor([0.6]))  # 1.5 * 0.6 / 1.5
    torch.testing.assert_close(terms["alive"], torch.tensor([1.0]))
    torch.testing.assert_close(terms["safety"], torch.tensor([0.0]))  # log 1 m
    torch.testing.assert_close(terms["smooth"], torch.tensor([-1.5]))
    torch.testing.assert_close(total, torch.tensor([0.1]))
