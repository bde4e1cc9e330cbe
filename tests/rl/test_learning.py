"""Does guided stage 2 learn? A short run on a sparse world lifts validation SR well above
the untrained refiner's (real env, PPO, guidance and evaluation code paths)."""

import json

import pytest
import torch
from torch import nn

from cenav.embodiments.profiles import get_profile
from cenav.eval.suite import SuiteSpec, generate_suite
from cenav.models.encoder import EncoderParams
from cenav.rl.adapt import AdaptConfig, adapt
from cenav.rl.env import EnvParams
from cenav.rl.policy import RefinerPolicy
from cenav.rl.ppo import PPOConfig
from cenav.rl.refiner import ActorCritic, RefinerParams
from cenav.rl.validation import validate_policy


class GoalDirectionExpert(nn.Module):
    """Synthetic stage-1 guide: proposes 1.2 m/s towards the goal plus Gaussian noise."""

    kind = "velflow"

    def sample(self, scan, state, n=1, generator=None):
        v = torch.cat([1.2 * state[:, :2], torch.zeros(state.shape[0], 1)], dim=1)
        noise = 0.1 * torch.randn(state.shape[0], n, 3, generator=generator)
        return v[:, None, :] + noise


@pytest.mark.slow
def test_guided_refiner_learns_to_reach_goals_in_a_sparse_forest(tmp_path):
    suite = generate_suite(SuiteSpec("sparse-test", size=12.0, levels=(10,), pairs_per_level=12,
                                     seed=7, min_distance=4.0))
    suite_file = tmp_path / "suite.json"
    suite_file.write_text(json.dumps(suite.to_json()))
    enc = EncoderParams(channels=(8, 16, 16), hidden=64, embed_dim=64)
    refiner = RefinerParams(encoder=enc, actor_hidden=(64,), critic_hidden=(64,))
    config = AdaptConfig(
        robot="go2", variant="cenav", iterations=60, num_envs=64, steps_per_iteration=16,
        validation_suite=str(suite_file), validation_every=20, checkpoint_every=20,
        env=EnvParams(world_size=12.0, num_obstacles=10, num_worlds=4, goal_min_distance=4.0,
                      max_episode_steps=150, pairs_per_world=32),
        ppo=PPOConfig(num_epochs=2, num_minibatches=2), refiner=refiner,
    )
    expert = GoalDirectionExpert()
    torch.manual_seed(0)
    untrained = RefinerPolicy(ActorCritic(get_profile("go2").limits, refiner), expert)
    base = validate_policy(untrained, "go2", str(suite_file))
    result = adapt(config, tmp_path / "run", expert=expert)
    final_sr = result.metrics["val/sr"]
    assert final_sr >= base["sr"] + 0.4, (base, result.history)
    assert result.time_to_90_s is not None and result.time_to_90_s <= result.ett_s
