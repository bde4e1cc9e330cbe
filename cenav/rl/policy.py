"""RefinerPolicy: a trained stage-2 stack (frozen expert → refiner mean) as a `Policy`."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor, nn

from cenav.embodiments.plant import VelocityLimits
from cenav.embodiments.robot import RobotProfile
from cenav.errors import ConfigError
from cenav.rl.checkpoint import load_checkpoint, resolve_checkpoint
from cenav.rl.refiner import ActorCritic, refiner_params_from_dict
from cenav.sim.observation import Observation

__all__ = [
    "RefinerPolicy",
    "bf16_linear_copy",
    "build_refiner",
    "load_expert_beside",
    "load_refiner_policy",
    "refiner_checkpoint_policy",
    "sample_reference",
]


def bf16_linear_copy(expert: nn.Module) -> nn.Module:
    """A copy of a frozen expert whose nn.Linear weights and biases are bf16: the cast that
    bf16 autocast makes of them on every call (frozen weights are not in autocast's cast
    cache), made once. Under autocast its samples equal the fp32 expert's bit for bit; it
    saves ~5 of ~55 ms per 1024-env VelFlow sample on one core (docs/DESIGN.md §5)."""
    import copy

    out = copy.deepcopy(expert)
    for m in out.modules():
        if isinstance(m, nn.Linear):
            m.to(torch.bfloat16)
    return out


def sample_reference(expert: nn.Module | None, scan: Tensor, state: Tensor,
                     generator: torch.Generator | None = None) -> Tensor:
    """One v_ref per env (E, 3) [m/s, m/s, rad/s] from the frozen expert (fresh z each
    call), or zeros when there is no expert. Runs without autograd."""
    if expert is None:
        return torch.zeros(scan.shape[0], 3, device=scan.device)
    with torch.no_grad():
        try:
            out = expert.sample(scan, state, 1, generator=generator)
        except TypeError:  # experts whose sample() takes no generator
            out = expert.sample(scan, state, 1)
    return out[:, 0].float()


def build_refiner(payload: dict) -> ActorCritic:
    """The ActorCritic described by a checkpoint payload, weights loaded, eval mode."""
    lim = VelocityLimits(*payload["limits"])
    try:
        model = ActorCritic(lim, refiner_params_from_dict(payload["refiner_params"]))
        model.load_state_dict(payload["model"])
    except (KeyError, TypeError, RuntimeError) as exc:
        raise ConfigError(f"refiner checkpoint does not match the refiner architecture: {exc}") from exc
    return model.eval()


class RefinerPolicy:
    """Deterministic refiner policy: command = V_lim (2 E[v_norm] - 1) given v_ref ~ expert.

    Args:
        model: the refiner; expert: the frozen guide (None for pure-RL / NavRL).
        seed: seed of the expert's z samples.
    """

    def __init__(self, model: ActorCritic, expert: nn.Module | None, seed: int = 0) -> None:
        self.model, self.expert = model.eval(), expert
        self.generator = torch.Generator().manual_seed(seed)

    def reset(self, mask: Tensor | None = None) -> None:
        """Stateless: nothing to clear."""

    @torch.no_grad()
    def command(self, scan: Tensor, state: Tensor) -> Tensor:
        """Commands (E, 3) for scan (E, 144) [m], state (E, 7)."""
        v_ref = sample_reference(self.expert, scan, state, self.generator)
        return self.model.mean_command(scan, state, v_ref if self.model.params.use_reference else None)

    def act(self, obs: Observation) -> Tensor:
        """Commands (E, 3) from obs.scan and obs.state only (the paper's observation)."""
        return self.command(obs.scan, obs.state)


def load_expert_beside(path: Path, payload: dict, device: torch.device | str = "cpu") -> nn.Module | None:
    """The expert stored next to a refiner checkpoint (None for expert-free variants)."""
    name = payload.get("expert_file")
    if name is None:
        return None
    from cenav.models.checkpoint import load_expert

    return load_expert(Path(path).parent / name, payload.get("expert_kind"), device)


def refiner_checkpoint_policy(path: Path, profile: RobotProfile | None, device: str) -> RefinerPolicy:
    """Registry loader (`cenav.eval.policies.CHECKPOINT_LOADERS["refiner"]`): the
    RefinerPolicy of a refiner checkpoint file. The refiner keeps the limits it was trained
    with, so a policy trained for one robot can be evaluated on another (Table 3)."""
    return load_refiner_policy(path, device)


def load_refiner_policy(path: Path | str, device: torch.device | str = "cpu", seed: int = 0) -> RefinerPolicy:
    """A RefinerPolicy from a refiner checkpoint (ConfigError if it is not one)."""
    path = resolve_checkpoint(path)
    payload = load_checkpoint(path)
    model = build_refiner(payload).to(device)
    return RefinerPolicy(model, load_expert_beside(path, payload, device), seed)
