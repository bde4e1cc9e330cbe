"""NavEnv: batched auto-reset, rewards from achieved motion, world-pool refresh."""

import pytest
import torch

from cenav.embodiments.ideal import IdealPlant
from cenav.rl.env import EnvParams, NavEnv
from cenav.rl.rewards import RewardWeights

SMALL = EnvParams(world_size=12.0, num_obstacles=15, num_worlds=2, goal_min_distance=4.0,
                  max_episode_steps=6, pairs_per_world=16)


@pytest.fixture(scope="module")
def env():
    return NavEnv(IdealPlant(16), SMALL, seed=3)


def test_standing_still_times_out_and_resets_every_env(env):
    stop = torch.zeros(16, 3)
    for _ in range(SMALL.max_episode_steps - 1):
        out = env.step(stop)
        assert not out.done.any()
    out = env.step(stop)
    assert out.timeout.all() and out.done.all()
    assert (out.episode_length == SMALL.max_episode_steps).all()
    assert (env.episode_step == 0).all()  # new episodes started
    scan, state = env.observe()
    assert scan.shape == (16, 144) and state.shape == (16, 7)
    assert (state[:, 6] >= SMALL.goal_min_distance - 1e-4).all()  # fresh distant goals
    assert set(out.terms) == set(RewardWeights().as_dict())


def test_driving_towards_goal_earns_progress_reward(env):
    _, state = env.observe()
    cmd = torch.cat([state[:, :2] * 1.0, torch.zeros(16, 1)], dim=1)  # goal direction, 1 m/s
    out = env.step(cmd)
    alive = ~out.done
    # R_distance = (d_{t-1} - d_t) / (dt v_max) = (1 m/s * 0.1 s) / (0.1 s * 1.5 m/s) = 2/3
    torch.testing.assert_close(out.terms["distance"][alive], torch.full((int(alive.sum()),), 2 / 3),
                               atol=1e-3, rtol=0)
    assert (out.terms["heading"][alive] > 0).all()


def test_collisions_end_episodes_with_penalty():
    env = NavEnv(IdealPlant(16), EnvParams(world_size=12.0, num_obstacles=40, num_worlds=2,
                                           goal_min_distance=4.0, max_episode_steps=500,
                                           pairs_per_world=16), seed=4)
    ahead = torch.tensor([[1.5, 0.0, 0.0]]).repeat(16, 1)
    collided = torch.zeros(16, dtype=torch.bool)
    for _ in range(120):  # straight ahead at 1.5 m/s hits a box or a wall within 12 s
        out = env.step(ahead)
        if out.collided.any():
            assert (out.terms["collision"][out.collided] == -50.0).all()
            assert out.done[out.collided].all() and not out.timeout[out.collided].any()
        collided |= out.collided
    assert collided.all()


def test_refresh_replaces_part_of_the_pool_and_keeps_indices_valid():
    env = NavEnv(IdealPlant(8), EnvParams(world_size=12.0, num_obstacles=15, num_worlds=4,
                                          replace_fraction=0.5, goal_min_distance=4.0,
                                          pairs_per_world=8), seed=5)
    before = env.world.boxes.clone()
    assert env.refresh_worlds() == 2
    assert env.world.num_worlds == 4
    assert (env.sim.world_idx < 4).all()
    changed = [not torch.equal(before[w], env.world.boxes[w]) for w in range(4)]
    assert any(changed)
    out = env.step(torch.zeros(8, 3))
    assert not out.collided.any()
