"""PPO hyper-parameters (`PPOConfig`), in a module of their own: no torch import, so that
the command line can show their defaults without loading torch."""

from __future__ import annotations

from dataclasses import dataclass

from cenav.errors import ConfigError

__all__ = ["PPOConfig"]


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (learning rates from paper §4.1; the rest rsl_rl defaults/ours)."""

    num_epochs: int = 3  # ours (CPU budget; rsl_rl 5)
    num_minibatches: int = 4  # rsl_rl default
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    value_clip: float = 0.2
    value_coef: float = 1.0
    entropy_coef: float = 0.005
    max_grad_norm: float = 1.0
    actor_lr: float = 5e-4  # paper §4.1 implementation details
    critic_lr: float = 1e-3  # paper §4.1
    encoder_lr: float = 1e-3  # paper §4.1 ("shared feature extractor")
    bf16: bool = True  # bf16 autocast of the update where the CPU has native bf16 (docs/DESIGN.md §5)

    def __post_init__(self) -> None:
        for name in ("num_epochs", "num_minibatches"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"PPOConfig.{name} must be > 0, got {getattr(self, name)}")
