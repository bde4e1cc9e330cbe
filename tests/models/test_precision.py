"""bf16 autocast only where the CPU runs bf16 natively (cenav.models.precision)."""

from __future__ import annotations

import torch

from cenav.embodiments.plant import VelocityLimits
from cenav.models.precision import bf16_autocast, native_bf16, uses_bf16
from cenav.rl.ppo import PPO, PPOConfig
from cenav.rl.refiner import ActorCritic


def test_a_cpu_computation_is_bf16_exactly_when_asked_and_native() -> None:
    assert uses_bf16(True, "cpu") is native_bf16()
    assert uses_bf16(False, "cpu") is False
    with bf16_autocast(True, "cpu"):
        assert torch.is_autocast_enabled("cpu") is native_bf16()
        y = torch.nn.Linear(4, 2)(torch.ones(3, 4))
    assert y.dtype == (torch.bfloat16 if native_bf16() else torch.float32)
    with bf16_autocast(False, "cpu"):
        assert not torch.is_autocast_enabled("cpu")


def test_the_ppo_update_follows_the_cpus_precision() -> None:
    model = ActorCritic(VelocityLimits(1.0, 0.5, 1.0))
    on = PPO(model, PPOConfig(bf16=True), 4, 2, 144, guide_scale=1.0)
    with on._autocast():
        assert torch.is_autocast_enabled("cpu") is native_bf16()
    off = PPO(model, PPOConfig(bf16=False), 4, 2, 144, guide_scale=1.0)
    with off._autocast():
        assert not torch.is_autocast_enabled("cpu")
