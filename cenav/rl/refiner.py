"""The dynamics-aware refiner: own state encoder, Beta actor and critic (paper §3.4).

guided state s_guided = StateEncoder(scan, state) ⊕ v_ref / V_dwa (3, normalised);
the actor gives a Beta distribution over v_norm ∈ [0, 1]^3 and the command is
v_final = lo + (hi − lo) · v_norm per axis over the robot's command range [lo, hi], which
is eq. eq:action_scale, V_lim · (2 · v_norm − 1), for a symmetric range (−V_lim, V_lim).
The encoder is shared by actor and critic (the paper's "shared feature extractor").

References: CE-Nav paper §3.4.1 (observation, eq:action_scale), §3.4.2 (refiner design).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import Tensor, nn
from torch.distributions import Beta

from cenav.embodiments.ideal import DWA_LIMITS
from cenav.embodiments.plant import VelocityLimits
from cenav.errors import ConfigError
from cenav.models.encoder import EncoderParams, StateEncoder

__all__ = [
    "ACTION_EPS",
    "ActorCritic",
    "RefinerParams",
    "refiner_params_from_dict",
    "scale_action",
    "unscale_action",
]

ACTION_EPS = 1e-4  # v_norm is kept in [eps, 1 - eps] so the Beta log-density stays finite


@dataclass(frozen=True)
class RefinerParams:
    """Architecture of the refiner networks.

    Attributes:
        encoder: the refiner's own state encoder (paper §3.4.2; 256-D embedding).
        actor_hidden, critic_hidden: MLP widths after the guided state (ours).
        use_reference: append v_ref to the embedding (False for the pure-RL ablation).
        beta_offset: alpha, beta = softplus(x) + beta_offset (>= 1 keeps the Beta unimodal).
    """

    encoder: EncoderParams = field(default_factory=EncoderParams)
    actor_hidden: tuple[int, ...] = (256, 128)
    critic_hidden: tuple[int, ...] = (256, 128)
    use_reference: bool = True
    beta_offset: float = 1.0

    def __post_init__(self) -> None:
        if not self.beta_offset >= 1.0:  # also refuses NaN
            raise ConfigError(f"beta_offset must be >= 1 (a unimodal Beta), got {self.beta_offset}")


def refiner_params_from_dict(values: dict) -> RefinerParams:
    """Inverse of dataclasses.asdict(RefinerParams) (checkpoints store plain dicts)."""
    values = dict(values)
    enc = {k: tuple(v) if isinstance(v, list) else v for k, v in values.pop("encoder").items()}
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return RefinerParams(encoder=EncoderParams(**enc), **values)


def _centre_half(limits: Tensor) -> tuple[Tensor, Tensor]:
    """(c, h) = ((lo + hi) / 2, (hi − lo) / 2) of `limits`: (2, 3) rows [lo; hi], or (3,)
    V_lim meaning the symmetric range (−V_lim, V_lim) (c = 0, h = V_lim)."""
    if limits.dim() == 1:
        return torch.zeros_like(limits), limits
    lo, hi = limits[0], limits[1]
    return (lo + hi) * 0.5, (hi - lo) * 0.5


def scale_action(v_norm: Tensor, limits: Tensor) -> Tensor:
    """v_final = lo + (hi − lo) · v_norm = c + h · (2 · v_norm − 1) per axis (eq.
    eq:action_scale on the range [lo, hi]; V_lim · (2 · v_norm − 1) when lo = −hi = −V_lim).

    Args: v_norm (..., 3) in [0, 1]; limits (2, 3) rows [lo; hi], or (3,) V_lim.
    Returns: (..., 3) commands [m/s, m/s, rad/s].
    """
    centre, half = _centre_half(limits)
    return half * (2.0 * v_norm - 1.0) + centre


def unscale_action(command: Tensor, limits: Tensor) -> Tensor:
    """Inverse of `scale_action`: v_norm = ((command − c) / h + 1) / 2, clipped to [0, 1];
    0.5 on an axis with zero range (every v_norm gives its only command, 0)."""
    centre, half = _centre_half(limits)
    safe = torch.where(half > 0, half, torch.ones_like(half))
    v_norm = (((command - centre) / safe + 1.0) * 0.5).clamp(0.0, 1.0)
    return torch.where(half > 0, v_norm, torch.full_like(v_norm, 0.5))


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """Refiner actor-critic over the guided state.

    Args:
        limits: the robot's command range; buffer `limits` (2, 3) holds its rows
            [lower; upper] (eq. eq:action_scale on that range).
        params: architecture.
    """

    def __init__(self, limits: VelocityLimits, params: RefinerParams = RefinerParams()) -> None:
        super().__init__()
        self.params = params
        self.encoder = StateEncoder(params.encoder)
        guided = self.encoder.embed_dim + (3 if params.use_reference else 0)
        self.actor = _mlp([guided, *params.actor_hidden, 6])
        self.critic = _mlp([guided, *params.critic_hidden, 1])
        # Small last actor layer: initial Beta(≈1.7, ≈1.7), mean v_norm = 1/2: the middle of
        # the range (zero command for a symmetric range).
        nn.init.uniform_(self.actor[-1].weight, -1e-3, 1e-3)
        nn.init.zeros_(self.actor[-1].bias)
        self.register_buffer("limits", torch.stack(limits.bounds()))  # (2, 3) [lower; upper]
        self.register_buffer("ref_scale", DWA_LIMITS.as_tensor())

    def _load_from_state_dict(self, state_dict: dict, prefix: str, *args: object, **kwargs: object) -> None:
        """Accept checkpoints written before ranges: a (3,) `limits` V_lim is (−V_lim, V_lim)."""
        key = prefix + "limits"
        old = state_dict.get(key)
        if isinstance(old, Tensor) and old.dim() == 1:
            state_dict[key] = torch.stack([-old, old])
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)  # type: ignore[arg-type]

    def guided_state(self, scan: Tensor, state: Tensor, v_ref: Tensor | None) -> Tensor:
        """s_guided (E, 256[+3]) = embedding ⊕ v_ref / V_dwa; v_ref (E, 3) physical units."""
        emb = self.encoder(scan, state)
        if not self.params.use_reference:
            return emb
        assert v_ref is not None, "this refiner needs v_ref"
        return torch.cat([emb, (v_ref / self.ref_scale).to(emb.dtype)], dim=-1)

    def distribution_from(self, guided: Tensor) -> Beta:
        """Beta over v_norm (E, 3) from the guided state; computed in float32.

        Without torch.distributions' argument checks: softplus + beta_offset (>= 1,
        `RefinerParams`) is a valid concentration whenever it is finite, and callers clamp
        v_norm into (0, 1) (`ACTION_EPS`); the checks cost ~0.5 ms of ~2 ms per 6,144-sample
        minibatch. One `isfinite` stays: a diverged actor (NaN or inf) raises
        FloatingPointError here, as the checks did, instead of sampling NaN commands."""
        out = self.actor(guided).float()
        conc = nn.functional.softplus(out) + self.params.beta_offset
        if not bool(torch.isfinite(conc).all()):
            raise FloatingPointError("the refiner's Beta concentrations are not finite: the policy diverged")
        return Beta(conc[:, :3], conc[:, 3:], validate_args=False)

    def value_from(self, guided: Tensor) -> Tensor:
        """V(s_guided) (E,) float32."""
        return self.critic(guided).float().squeeze(-1)

    def _present(self, like: Tensor) -> Tensor:
        """(3,) 1 for an axis with a non-zero range, 0 for one the robot lacks."""
        return (self.limits[1] > self.limits[0]).to(like.dtype)

    def log_prob(self, dist: Beta, v_norm: Tensor) -> Tensor:
        """log π(v_norm) (E,) = Σ_i log Beta_i(v_norm_i) over the robot's axes: an axis it
        lacks has one command whatever v_norm_i, so it is not part of the action."""
        return (dist.log_prob(v_norm) * self._present(v_norm)).sum(-1)

    def entropy(self, dist: Beta) -> Tensor:
        """Entropy (E,) of the action: Σ over the robot's axes (see `log_prob`)."""
        ent = dist.entropy()
        return (ent * self._present(ent)).sum(-1)

    def act(self, scan: Tensor, state: Tensor, v_ref: Tensor | None) -> tuple[Tensor, Tensor, Tensor]:
        """Sample v_norm: returns (v_norm (E, 3), log_prob (E,), value (E,))."""
        guided = self.guided_state(scan, state, v_ref)
        dist = self.distribution_from(guided)
        v_norm = dist.sample().clamp(ACTION_EPS, 1.0 - ACTION_EPS)
        return v_norm, self.log_prob(dist, v_norm), self.value_from(guided)

    def mean_command(self, scan: Tensor, state: Tensor, v_ref: Tensor | None) -> Tensor:
        """Deterministic command lo + (hi - lo) E[v_norm] (E, 3) in physical units."""
        dist = self.distribution_from(self.guided_state(scan, state, v_ref))
        return scale_action(dist.mean, self.limits)

    def value(self, scan: Tensor, state: Tensor, v_ref: Tensor | None) -> Tensor:
        """V(s) (E,)."""
        return self.value_from(self.guided_state(scan, state, v_ref))

    def param_groups(self, actor_lr: float, critic_lr: float, encoder_lr: float) -> list[dict]:
        """Adam parameter groups: actor 5e-4, critic 1e-3, shared extractor 1e-3 (paper §4.1)."""
        return [
            {"params": list(self.actor.parameters()), "lr": actor_lr, "name": "actor"},
            {"params": list(self.critic.parameters()), "lr": critic_lr, "name": "critic"},
            {"params": list(self.encoder.parameters()), "lr": encoder_lr, "name": "encoder"},
        ]
