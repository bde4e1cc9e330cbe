"""Guided PPO on env-free problems: it climbs a reward and follows the guide."""

import torch

from cenav.embodiments.plant import VelocityLimits
from cenav.models.encoder import EncoderParams
from cenav.rl.ppo import PPO, PPOConfig
from cenav.rl.refiner import ActorCritic, RefinerParams

LIM = VelocityLimits(1.0, 1.0, 1.0)
E, T = 32, 4
SMALL = EncoderParams(channels=(4, 8, 8), hidden=32, embed_dim=32)


def _small(use_reference: bool = True) -> RefinerParams:
    return RefinerParams(encoder=SMALL, actor_hidden=(32,), critic_hidden=(32,), use_reference=use_reference)


def _obs():
    return torch.full((E, 144), 4.0), torch.tensor([[1.0, 0, 0, 0, 0, 0, 5.0]]).repeat(E, 1)


def _bandit_iteration(ppo: PPO, target: torch.Tensor, guide_weight: float, v_ref: torch.Tensor) -> dict:
    scan, state = _obs()
    for _ in range(T):
        cmd = ppo.act(scan, state, v_ref)
        reward = -(cmd - target).square().sum(-1)
        ppo.process_env_step(reward, torch.ones(E, dtype=torch.bool), torch.zeros(E, dtype=torch.bool))
    ppo.compute_returns(scan, state, v_ref)
    return ppo.update(guide_weight)


def test_ppo_moves_mean_command_towards_rewarded_action():
    torch.manual_seed(0)
    model = ActorCritic(LIM, _small(False))
    ppo = PPO(model, PPOConfig(bf16=False, num_epochs=4), E, T, 144, guide_scale=1.0)
    target = torch.tensor([0.6, -0.4, 0.5])
    scan, state = _obs()
    before = (model.mean_command(scan, state, None)[0] - target).norm()
    for _ in range(15):
        out = _bandit_iteration(ppo, target, 0.0, torch.zeros(E, 3))
    after = (model.mean_command(scan, state, None)[0] - target).norm()
    assert after < 0.5 * before
    assert set(out) >= {"loss/ppo", "loss/guide", "loss/value", "loss/entropy", "policy/kl"}
    assert out["loss/guide"] == 0.0


def test_guidance_loss_pulls_mean_command_to_scaled_reference():
    torch.manual_seed(0)
    model = ActorCritic(LIM, _small())
    ppo = PPO(model, PPOConfig(bf16=False), E, T, 144, guide_scale=0.5)
    v_ref = torch.tensor([[1.2, 0.8, -1.0]]).repeat(E, 1)
    scan, state = _obs()
    target = 0.5 * v_ref[0]
    before = (model.mean_command(scan, state, v_ref)[0] - target).norm()
    for _ in range(15):  # reward is flat: only the guide moves the mean
        for _ in range(T):
            ppo.act(scan, state, v_ref)
            ppo.process_env_step(torch.zeros(E), torch.ones(E, dtype=torch.bool), torch.zeros(E, dtype=torch.bool))
        ppo.compute_returns(scan, state, v_ref)
        out = ppo.update(5.0)
    after = (model.mean_command(scan, state, v_ref)[0] - target).norm()
    assert after < 0.3 * before
    assert out["loss/guide"] > 0.0


def test_bf16_update_runs_and_returns_finite_losses():
    torch.manual_seed(0)
    model = ActorCritic(LIM, _small())
    ppo = PPO(model, PPOConfig(bf16=True), E, T, 144, guide_scale=1.0)
    out = _bandit_iteration(ppo, torch.zeros(3), 0.5, torch.zeros(E, 3))
    assert all(torch.isfinite(torch.tensor(v)) for v in out.values())


def test_timeouts_bootstrap_with_value_of_truncated_state():
    model = ActorCritic(LIM, _small(False))
    ppo = PPO(model, PPOConfig(gamma=0.9), E, 1, 144, guide_scale=1.0)
    scan, state = _obs()
    ppo.act(scan, state, torch.zeros(E, 3))
    value = ppo.storage.value[0].clone()
    timeout = torch.zeros(E, dtype=torch.bool)
    timeout[:3] = True
    ppo.process_env_step(torch.ones(E), torch.ones(E, dtype=torch.bool), timeout)
    torch.testing.assert_close(ppo.storage.reward[0, :3], 1.0 + 0.9 * value[:3])
    torch.testing.assert_close(ppo.storage.reward[0, 3:], torch.ones(E - 3))
