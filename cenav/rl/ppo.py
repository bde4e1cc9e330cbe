"""Guided PPO: L_total = L_PPO + λ · L_guide (eq. eq:total_loss), rsl_rl-style methods.

The runner owns the loop; this class offers `act`, `process_env_step`, `compute_returns`
and `update`. References: Schulman et al. 2017 (clipped surrogate); CE-Nav §3.4.2.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import torch
from torch import Tensor, nn

from cenav.models.precision import bf16_autocast
from cenav.rl.gae import compute_gae, normalize_advantages
from cenav.rl.guidance import guidance_loss
from cenav.rl.ppo_config import PPOConfig
from cenav.rl.refiner import ACTION_EPS, ActorCritic, scale_action
from cenav.rl.storage import RolloutStorage

__all__ = ["PPO", "PPOConfig", "StopRequested"]


class StopRequested(Exception):
    """Raised inside a rollout or an update when its `stop` poll turned true; the caller
    (`TrainingRun.train_iteration`) abandons the iteration."""


class PPO:
    """Guided PPO over a refiner `ActorCritic`.

    Args:
        model: the refiner.
        config: hyper-parameters.
        num_envs: batch size E; num_steps: rollout length T per iteration; num_rays: R.
        guide_scale: `scale` of eq. eq:guide_loss (see `guidance_scale`).
    """

    def __init__(self, model: ActorCritic, config: PPOConfig, num_envs: int, num_steps: int,
                 num_rays: int, guide_scale: float, device: torch.device | str = "cpu") -> None:
        self.model, self.config, self.guide_scale = model, config, guide_scale
        self.device = torch.device(device)
        self.optimizer = torch.optim.Adam(
            model.param_groups(config.actor_lr, config.critic_lr, config.encoder_lr)
        )
        self.storage = RolloutStorage(num_steps, num_envs, num_rays, device=device)
        self._last_value: Tensor | None = None
        self.generator = torch.Generator().manual_seed(0)

    def _autocast(self) -> contextlib.AbstractContextManager:
        return bf16_autocast(self.config.bf16 and self.device.type == "cpu", self.device)

    @torch.no_grad()
    def act(self, scan: Tensor, state: Tensor, v_ref: Tensor) -> Tensor:
        """Sample an action and record the observation; returns the command (E, 3) [phys]."""
        with self._autocast():
            v_norm, log_prob, value = self.model.act(scan, state, v_ref)
        self.storage.add_observation(scan, state, v_ref, v_norm, log_prob, value)
        self._last_value = value
        return scale_action(v_norm, self.model.limits)

    def process_env_step(self, reward: Tensor, done: Tensor, timeout: Tensor) -> None:
        """Store reward (E,) and done (E,) bool; time-outs (E,) bool bootstrap:
        r_t += gamma * V(s_t) (the value of the truncated state, rsl_rl convention)."""
        assert self._last_value is not None
        reward = reward + self.config.gamma * self._last_value * timeout.float()
        self.storage.add_outcome(reward, done)

    @torch.no_grad()
    def compute_returns(self, scan: Tensor, state: Tensor, v_ref: Tensor) -> None:
        """GAE over the stored rollout, bootstrapped with V of the current observation."""
        with self._autocast():
            last_value = self.model.value(scan, state, v_ref)
        s = self.storage
        s.advantage, s.ret = compute_gae(
            s.reward, s.value, s.done, last_value, self.config.gamma, self.config.gae_lambda
        )

    def update(self, guide_weight: float, stop: Callable[[], bool] | None = None) -> dict[str, float]:
        """PPO epochs over the rollout with L_total = L_PPO + λ L_guide; clears storage.

        `stop` (optional) is polled before every minibatch step; once it is true the update
        raises `StopRequested`, leaving the model partly updated (the caller restores it).
        Returns mean losses: "loss/ppo" (surrogate + value + entropy), "loss/surrogate",
        "loss/value", "loss/entropy", "loss/guide", "loss/total", "policy/kl".
        """
        cfg, s = self.config, self.storage
        s.advantage = normalize_advantages(s.advantage)
        use_guide = self.model.params.use_reference and guide_weight > 0
        sums = dict.fromkeys(("surrogate", "value", "entropy", "guide", "ppo", "total", "kl"), 0.0)
        count = 0
        for _ in range(cfg.num_epochs):
            for mb in s.minibatches(cfg.num_minibatches, self.generator):
                if stop is not None and stop():
                    raise StopRequested
                with self._autocast():
                    guided = self.model.guided_state(mb.scan, mb.state, mb.v_ref)
                    dist = self.model.distribution_from(guided)
                    value = self.model.value_from(guided)
                v_norm = mb.v_norm.clamp(ACTION_EPS, 1.0 - ACTION_EPS)
                log_prob = self.model.log_prob(dist, v_norm)  # over the robot's axes
                ratio = torch.exp(log_prob - mb.log_prob)
                surrogate = -torch.min(
                    ratio * mb.advantage, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * mb.advantage
                ).mean()
                # value clipping: V_clip = V_old + clip(V - V_old, -c, c)
                v_clipped = mb.value + (value - mb.value).clamp(-cfg.value_clip, cfg.value_clip)
                value_loss = torch.max((value - mb.ret).square(), (v_clipped - mb.ret).square()).mean()
                entropy = self.model.entropy(dist).mean()
                ppo_loss = surrogate + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
                if use_guide:
                    mean_cmd = scale_action(dist.mean, self.model.limits)
                    guide = guidance_loss(mean_cmd, mb.v_ref, self.guide_scale, self.model.limits)
                else:
                    guide = torch.zeros((), device=ppo_loss.device)
                total = ppo_loss + guide_weight * guide
                self.optimizer.zero_grad(set_to_none=True)
                total.backward()
                nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    kl = (mb.log_prob - log_prob).mean()
                for k, v in (("surrogate", surrogate), ("value", value_loss), ("entropy", entropy),
                             ("guide", guide), ("ppo", ppo_loss), ("total", total), ("kl", kl)):
                    sums[k] += float(v.detach())
                count += 1
        s.clear()
        out = {f"loss/{k}": v / count for k, v in sums.items() if k != "kl"}
        out["policy/kl"] = sums["kl"] / count
        return out
