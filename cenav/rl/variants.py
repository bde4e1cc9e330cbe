"""Stage-2 variants by name: CE-Nav, its ablations (Table tab:ablation_results) and the
NavRL baseline (Table tab:main_results), all trained by the same runner.

The names and each variant's guide kind come from `cenav.vocabulary`; this module holds
the recipes."""

from __future__ import annotations

from dataclasses import dataclass

from cenav import vocabulary
from cenav.errors import ConfigError
from cenav.rl.guidance import LambdaSchedule

__all__ = ["VARIANTS", "Variant", "get_variant"]


@dataclass(frozen=True)
class Variant:
    """What distinguishes one stage-2 training recipe.

    Attributes:
        name: registry key.
        expert_kind: kind of the frozen guide ("velflow", "regression", "diffusion") or None
            (no guide, no v_ref input).
        curriculum: λ follows the paper's curriculum (True) or stays at `static_lambda`.
        static_lambda: λ when `curriculum` is False.
        reward: "cenav" (Table tab:reward_function_detailed) or "navrl".
        description: one line for help texts and reports.
    """

    name: str
    expert_kind: str | None
    curriculum: bool = True
    static_lambda: float = 0.0
    reward: str = "cenav"
    description: str = ""

    @property
    def uses_expert(self) -> bool:
        """Whether the refiner is conditioned on and guided by an expert's v_ref."""
        return self.expert_kind is not None

    def schedule(self, planned_iterations: int) -> LambdaSchedule:
        """λ schedule for a run of `planned_iterations` (see LambdaSchedule.for_budget)."""
        if self.curriculum and self.uses_expert:
            return LambdaSchedule.for_budget(planned_iterations)
        return LambdaSchedule.static(self.static_lambda if self.uses_expert else 0.0)


# what each variant of `cenav.vocabulary.VARIANTS` changes besides its guide's kind
_RECIPES: dict[str, dict[str, object]] = {
    "cenav": {"description": "VelFlow guide + λ curriculum (CE-Nav)"},
    "pure-rl": {"curriculum": False, "description": "no guide, no v_ref (CE-Nav_pure-rl)"},
    "regr-rl": {"description": "MLP regression guide (CE-Nav_regr-rl)"},
    "dp-rl": {"description": "diffusion-policy guide (CE-Nav_dp-rl)"},
    "lambda-0.5": {"curriculum": False, "static_lambda": 0.5,
                   "description": "VelFlow guide, static λ = 0.5 (CE-Nav_λ=0.5)"},
    "navrl": {"curriculum": False, "reward": "navrl",
              "description": "end-to-end PPO with NavRL's reward (baseline)"},
}
if set(_RECIPES) != set(vocabulary.VARIANTS):  # a name added to the vocabulary needs its recipe here
    raise RuntimeError(f"variant recipes {sorted(_RECIPES)} != cenav.vocabulary.VARIANTS "
                       f"{sorted(vocabulary.VARIANTS)}")

VARIANTS: dict[str, Variant] = {
    name: Variant(name, vocabulary.VARIANT_EXPERT[name], **_RECIPES[name])  # type: ignore[arg-type]
    for name in vocabulary.VARIANTS
}


def get_variant(name: str) -> Variant:
    """The variant called `name`; ConfigError listing the choices otherwise."""
    try:
        return VARIANTS[name]
    except KeyError:
        raise ConfigError(f"unknown variant {name!r}; choose one of: {', '.join(VARIANTS)}") from None
