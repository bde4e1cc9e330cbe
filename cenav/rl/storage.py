"""RolloutStorage: the (num_steps, num_envs, ...) buffers of one PPO iteration."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import torch
from torch import Tensor

__all__ = ["Minibatch", "RolloutStorage"]


@dataclass(frozen=True)
class Minibatch:
    """Flattened samples (N = num_steps * num_envs / num_minibatches) for one PPO step.

    scan (N, R); state (N, 7); v_ref (N, 3); v_norm (N, 3) sampled actions; log_prob (N,),
    value (N,), advantage (N,), ret (N,) from the rollout.
    """

    scan: Tensor
    state: Tensor
    v_ref: Tensor
    v_norm: Tensor
    log_prob: Tensor
    value: Tensor
    advantage: Tensor
    ret: Tensor


class RolloutStorage:
    """Pre-allocated rollout buffers; `step` counts the transitions written so far.

    Attributes (T = num_steps, E = num_envs): scan (T, E, R) float32; state (T, E, 7);
    v_ref (T, E, 3); v_norm (T, E, 3); log_prob, value, reward (T, E) float32;
    done (T, E) bool; advantage, ret (T, E) after `compute_returns`.
    """

    def __init__(self, num_steps: int, num_envs: int, num_rays: int, state_dim: int = 7,
                 device: torch.device | str = "cpu") -> None:
        self.num_steps, self.num_envs = num_steps, num_envs
        z = lambda *s: torch.zeros(num_steps, num_envs, *s, device=device)  # noqa: E731
        self.scan, self.state = z(num_rays), z(state_dim)
        self.v_ref, self.v_norm = z(3), z(3)
        self.log_prob, self.value, self.reward = z(), z(), z()
        self.done = torch.zeros(num_steps, num_envs, dtype=torch.bool, device=device)
        self.advantage, self.ret = z(), z()
        self.step = 0

    def add_observation(self, scan: Tensor, state: Tensor, v_ref: Tensor, v_norm: Tensor,
                        log_prob: Tensor, value: Tensor) -> None:
        """What the policy saw and did at step `self.step` (all (E, ...))."""
        t = self.step
        self.scan[t], self.state[t], self.v_ref[t] = scan, state, v_ref
        self.v_norm[t], self.log_prob[t], self.value[t] = v_norm, log_prob, value

    def add_outcome(self, reward: Tensor, done: Tensor) -> None:
        """Reward (E,) and done (E,) of step `self.step`; advances the step counter."""
        self.reward[self.step], self.done[self.step] = reward, done
        self.step += 1

    def clear(self) -> None:
        """Start a new rollout."""
        self.step = 0

    def minibatches(self, num_minibatches: int, generator: torch.Generator | None = None) -> Iterator[Minibatch]:
        """Random disjoint minibatches over all T * E samples."""
        n = self.num_steps * self.num_envs
        perm = torch.randperm(n, generator=generator, device="cpu").to(self.scan.device)
        size = n // num_minibatches
        flat = lambda x: x.reshape(n, *x.shape[2:])  # noqa: E731
        tensors = [flat(x) for x in (self.scan, self.state, self.v_ref, self.v_norm,
                                     self.log_prob, self.value, self.advantage, self.ret)]
        for i in range(num_minibatches):
            idx = perm[i * size:(i + 1) * size]
            yield Minibatch(*(x[idx] for x in tensors))
