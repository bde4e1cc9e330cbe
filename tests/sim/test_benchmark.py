"""`bench sim` measures a full step and rejects bad sizes with one-line errors."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from cenav.cli.main import _app
from cenav.errors import ConfigError
from cenav.sim.benchmark import SimBenchConfig, run_sim_benchmark


@pytest.fixture(autouse=True)
def _eager(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CENAV_COMPILE", "0")


def test_small_benchmark_reports_positive_throughput_for_the_go2_plant() -> None:
    res = run_sim_benchmark(SimBenchConfig(envs=16, obstacles=20, size=10.0, steps=3, warmup=1, worlds=2))
    assert res.env_steps_per_s > 0 and res.scan_env_steps_per_s > 0
    assert res.plant == "go2" and res.note == ""


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"envs": 0}, "--envs"), ({"obstacles": -1}, "--obstacles"), ({"size": 0.0}, "--size"), ({"steps": 0}, "--steps"), ({"warmup": -1}, "--warmup")],
)
def test_bad_benchmark_sizes_raise_config_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        SimBenchConfig(**kwargs)


def test_cli_prints_json_with_the_throughput() -> None:
    result = CliRunner().invoke(
        _app, ["bench", "sim", "--envs", "8", "--obstacles", "10", "--size", "8", "--steps", "2", "--warmup", "1", "--json"]
    )
    assert result.exit_code == 0, result.output
    assert '"env_steps_per_s"' in result.output and '"k_sector"' in result.output
