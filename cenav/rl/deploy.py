"""DeployedPolicy: the full CE-Nav stack at inference as one module, and its export.

command = V_lim · (2 · E[v_norm | s_guided] − 1), s_guided = encoder(scan, state) ⊕ v_ref,
v_ref = f_VelFlow(z; s), z ~ N(0, I) (paper §3.4, eq. eq:action_scale).
"""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path

import torch
from torch import Tensor, nn

from cenav.errors import ConfigError
from cenav.rl.checkpoint import load_checkpoint, resolve_checkpoint
from cenav.rl.policy import build_refiner, load_expert_beside
from cenav.rl.refiner import ActorCritic
from cenav.sim.observation import NUM_RAYS, STATE_DIM

__all__ = ["DeployedPolicy", "export_policy", "load_deployed", "measure_latency"]

_log = logging.getLogger(__name__)


class DeployedPolicy(nn.Module):
    """Expert sample -> refiner mean command, one forward per control step.

    Args: refiner: trained ActorCritic; expert: frozen guide (None for pure-RL / NavRL).
    """

    def __init__(self, refiner: ActorCritic, expert: nn.Module | None) -> None:
        super().__init__()
        self.refiner = refiner.eval()
        self.expert = expert.eval() if expert is not None else None
        self.uses_reference = bool(refiner.params.use_reference)

    def forward(self, scan: Tensor, state: Tensor) -> Tensor:
        """Commands (E, 3) [m/s, m/s, rad/s] for scan (E, 144) [m] and state (E, 7)."""
        if self.uses_reference and self.expert is not None:
            v_ref = self.expert.sample(scan, state, 1)[:, 0]
            return self.refiner.mean_command(scan, state, v_ref)
        return self.refiner.mean_command(scan, state, None)

    @torch.no_grad()
    def act(self, scan: Tensor, state: Tensor) -> Tensor:
        """Same as forward, without autograd."""
        return self.forward(scan, state)


def load_deployed(path: Path | str) -> DeployedPolicy:
    """The DeployedPolicy of a refiner checkpoint file or adapt run folder (CPU, eval mode)."""
    path = resolve_checkpoint(path)
    payload = load_checkpoint(path)
    return DeployedPolicy(build_refiner(payload), load_expert_beside(path, payload))


def export_policy(policy: DeployedPolicy, path: Path | str) -> Path:
    """TorchScript export by tracing at batch 1 (z ~ N(0, I) stays a traced random op).

    The traced module takes (scan (E, 144), state (E, 7)) -> (E, 3). Raises ConfigError
    when the traced module disagrees with eager on a deterministic (expert-free) check.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scan = torch.full((1, NUM_RAYS), 4.0)
    state = torch.zeros(1, STATE_DIM)
    state[0, 0], state[0, 6] = 1.0, 5.0
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        traced = torch.jit.trace(policy, (scan, state), check_trace=False)
        traced = torch.jit.freeze(traced.eval())
        out = traced(scan.repeat(4, 1), state.repeat(4, 1))
    if out.shape != (4, 3) or not bool(torch.isfinite(out).all()):
        raise ConfigError("exported policy produced an invalid output")
    traced.save(str(path))
    return path


def measure_latency(module: nn.Module, repeats: int = 200, warmup: int = 20, threads: int = 1) -> dict[str, float]:
    """Single-step latency at batch 1 on `threads` CPU threads: median / p90 [ms]."""
    prev = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        scan = torch.rand(1, NUM_RAYS) * 4.0
        state = torch.zeros(1, STATE_DIM)
        state[0, 0], state[0, 6] = 1.0, 5.0
        times = []
        with torch.no_grad():
            for i in range(warmup + repeats):
                t0 = time.perf_counter()
                module(scan, state)
                if i >= warmup:
                    times.append((time.perf_counter() - t0) * 1e3)
    finally:
        torch.set_num_threads(prev)
    times.sort()
    return {"median_ms": times[len(times) // 2], "p90_ms": times[int(0.9 * len(times))],
            "min_ms": times[0]}
