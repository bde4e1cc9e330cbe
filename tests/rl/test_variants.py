"""Variant registry and AdaptConfig validation: user errors are ConfigErrors."""

import pytest

from cenav.errors import ConfigError
from cenav.rl.adapt import AdaptConfig, time_to_fraction
from cenav.rl.variants import VARIANTS, get_variant


def test_registry_holds_paper_ablations_and_navrl_baseline():
    assert set(VARIANTS) == {"cenav", "pure-rl", "regr-rl", "dp-rl", "lambda-0.5", "navrl"}
    assert get_variant("cenav").expert_kind == "velflow"
    assert get_variant("regr-rl").expert_kind == "regression"
    assert get_variant("dp-rl").expert_kind == "diffusion"
    assert not get_variant("pure-rl").uses_expert and not get_variant("navrl").uses_expert
    assert get_variant("navrl").reward == "navrl"


def test_schedules_per_variant():
    assert get_variant("cenav").schedule(200)(150) == pytest.approx(0.05)
    assert get_variant("lambda-0.5").schedule(200)(150) == 0.5
    assert get_variant("pure-rl").schedule(200)(0) == 0.0


def test_unknown_variant_lists_choices():
    with pytest.raises(ConfigError, match="pure-rl"):
        get_variant("bogus")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"minutes": 0, "iterations": 0},
        {"minutes": 5, "iterations": 10},
        {"minutes": -1},
        {"iterations": -3},
        {"iterations": 10, "num_envs": 0},
        {"iterations": 10, "variant": "nope"},
    ],
)
def test_bad_budgets_and_fields_raise_config_error(kwargs):
    cfg = AdaptConfig(**{"variant": "pure-rl", **kwargs})
    with pytest.raises(ConfigError):
        cfg.validate()


def test_guided_variant_without_expert_raises_config_error():
    with pytest.raises(ConfigError, match="expert"):
        AdaptConfig(variant="cenav", iterations=5).validate()


def test_time_to_ninety_percent_of_final_sr():
    hist = [{"time_s": 10.0, "sr": 0.1}, {"time_s": 20.0, "sr": 0.75}, {"time_s": 30.0, "sr": 0.8}]
    assert time_to_fraction(hist) == 20.0  # 0.75 >= 0.9 * 0.8
    assert time_to_fraction([]) is None
