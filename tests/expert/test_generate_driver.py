"""Relabelled states (DAgger): a driver moves the agent, DWA only labels, failed episodes kept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch import Tensor

from cenav.errors import ConfigError
from cenav.expert.dwa import DWAParams
from cenav.expert.generate import PRESETS, generate_dataset, rollout_shard
from cenav.sim.observation import Observation

TINY = PRESETS["tiny"]


def full_ahead(obs: Observation) -> Tensor:
    """A scan-blind driver: 1.5 m/s straight ahead, whatever is in the way."""
    cmd = torch.zeros(obs.num_envs, 3)
    cmd[:, 0] = 1.5
    return cmd


def test_a_driver_moves_the_agent_and_dwa_labels_every_visited_state() -> None:
    dwa = DWAParams()
    plain = rollout_shard(TINY, dwa, seed=3)
    driven = rollout_shard(TINY, dwa, seed=3, driver=full_ahead)
    assert driven.successes < driven.episodes  # the blind driver collides...
    assert len(driven.state) > 0  # ...and its states are kept all the same
    # states differ from DWA's own: the driver, not DWA, moved the agent
    assert not np.array_equal(driven.state[: len(plain.state)], plain.state[: len(driven.state)])
    # labels are DWA's kept candidates, inside the dynamic window of each state's velocity
    v = driven.state[driven.action_state, 3:6]
    step = np.array([dwa.max_accel, dwa.max_accel, dwa.max_delta_yaw_rate]) * dwa.dt
    slow = np.array([-dwa.min_accel, -dwa.min_accel, dwa.max_delta_yaw_rate]) * dwa.dt
    assert (np.abs(driven.action - v) <= np.maximum(step, slow) + 0.2).all()


def standing_still(obs: Observation) -> Tensor:
    """A driver that never moves: every episode times out."""
    return torch.zeros(obs.num_envs, 3)


def test_failed_episodes_are_kept_and_the_shard_stops_at_its_target() -> None:
    roll = rollout_shard(TINY, DWAParams(), seed=5, driver=standing_still)
    assert roll.successes == 0 and roll.episodes > 0
    assert len(roll.state) > 0  # the states of episodes that never reached their goal
    assert roll.steps < TINY.max_shard_steps  # timeouts commit pairs, so the shard ends
    np.testing.assert_allclose(roll.state[:, 3:6], 0.0)  # it never moved


def test_a_driven_shard_is_a_function_of_its_seed_alone() -> None:
    """The driver samples from torch's global RNG; each shard seeds it, so a resumed
    generation writes the shard an uninterrupted one writes."""
    def noisy(obs: Observation) -> Tensor:
        cmd = torch.zeros(obs.num_envs, 3)
        cmd[:, 0] = 1.0
        cmd[:, 2] = torch.randn(obs.num_envs)
        return cmd

    first = rollout_shard(TINY, DWAParams(), seed=9, driver=noisy)
    torch.manual_seed(123)  # another state of the global RNG, as after other shards
    torch.randn(1000)
    again = rollout_shard(TINY, DWAParams(), seed=9, driver=noisy)
    np.testing.assert_array_equal(first.state, again.state)
    np.testing.assert_array_equal(first.action, again.action)


def test_a_driver_needs_kept_labels_and_a_name_in_the_manifest(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="labels must be 'kept'"):
        rollout_shard(TINY, DWAParams(), seed=0, labels="best", driver=full_ahead)
    with pytest.raises(ConfigError, match="driver_id"):
        generate_dataset(TINY, tmp_path / "a", driver=full_ahead)
    with pytest.raises(ConfigError, match="driver_id"):
        generate_dataset(TINY, tmp_path / "b", driver_id="blind")
    ds, _ = generate_dataset(TINY, tmp_path / "c", driver=full_ahead, driver_id="blind")
    assert ds.params["driver"] == "blind"
    with pytest.raises(ConfigError, match="other parameters"):
        generate_dataset(TINY, tmp_path / "c")  # DWA-driven data is another dataset
