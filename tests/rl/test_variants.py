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


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        # the robot comes first: an unknown robot is named even when the expert is missing too
        ({"robot": "bogus", "variant": "cenav"}, "unknown robot 'bogus'; known: go2"),
        ({"variant": "cenav", "expert": "/nope.pt"}, "expert checkpoint /nope.pt does not exist (a checkpoint file, a pretrain folder, or a shipped expert: "),
        ({"variant": "cenav", "expert": "ge-regression"},
         "variant 'cenav' needs a velflow expert; shipped expert 'ge-regression' is a regression expert"),
        ({"validation_suite": "bogus"}, "validation_suite: unknown suite 'bogus' (built-in: paper, "),
        ({"final_suite": "bogus"}, "final_suite: unknown suite 'bogus' (built-in: paper, "),
        ({"final_suite": "missing.json"}, "final_suite: unknown suite 'missing.json'"),
    ],
)
def test_validate_refuses_robot_expert_and_suites_that_do_not_exist(kwargs, message):
    cfg = AdaptConfig(**{"variant": "pure-rl", "iterations": 1, **kwargs})
    with pytest.raises(ConfigError) as exc:
        cfg.validate()
    assert str(exc.value).startswith(message)


def test_validate_accepts_known_names_and_existing_files_loading_only_a_users_suite_file(tmp_path, monkeypatch):
    """No checkpoint and no built-in suite is loaded; a suite file is parsed (a bad one used to
    be refused only after the training, at its first validation or the final evaluation)."""
    from cenav.eval import suite as suites

    suite, expert = tmp_path / "mine.json", tmp_path / "expert.pt"
    suites.save_suite(suites.get_suite("smoke"), suite)
    expert.write_bytes(b"")
    real, read = suites.get_suite, []

    def loaded(*_args, **_kwargs):
        raise AssertionError("validate() loaded a checkpoint")

    def only_files(name: str):
        assert name not in suites.SUITES, f"validate() loaded the built-in suite {name!r}"
        read.append(name)
        return real(name)

    monkeypatch.setattr("cenav.models.checkpoint.load_expert_file", loaded)
    monkeypatch.setattr("cenav.eval.suite.get_suite", only_files)
    for kwargs in ({"variant": "cenav", "expert": "ge-velflow", "final_suite": "paper"},
                   {"variant": "regr-rl", "expert": "ge-regression"},
                   {"variant": "cenav", "expert": str(expert), "validation_suite": str(suite)},
                   {"variant": "cenav", "expert": "<in-memory>"},  # adapt(config, out, expert=module)
                   {"robot": "ideal", "validation_suite": "", "final_suite": "smoke"}):
        assert AdaptConfig(**{"variant": "pure-rl", "iterations": 1, **kwargs}).validate().name == kwargs.get(
            "variant", "pure-rl")
    assert read == [str(suite)]


def test_time_to_ninety_percent_of_final_sr():
    hist = [{"time_s": 10.0, "sr": 0.1}, {"time_s": 20.0, "sr": 0.75}, {"time_s": 30.0, "sr": 0.8}]
    assert time_to_fraction(hist) == 20.0  # 0.75 >= 0.9 * 0.8
    assert time_to_fraction([]) is None
