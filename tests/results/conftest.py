"""Hand-made results records: every number chosen so tests can check means and stds by hand."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from cenav.results.record import (
    CurvePoint,
    ExpertInfo,
    LevelResult,
    MachineInfo,
    ResultRecord,
    RunConfig,
    SuiteInfo,
    time_to_fraction,
)
from cenav.vocabulary import VARIANTS

SUITE = SuiteInfo("paper", 2, "c" * 64)
LEVELS = (100, 300, 500, 700)


def make_record(method: str, srs: Sequence[float], *, seed: int = 0, robot: str = "go2",
                curve: Sequence[tuple[float, int, float]] | None = None, ett_s: float = 1800.0,
                minutes: float = 30.0, job_id: str | None = None, suite: SuiteInfo = SUITE) -> ResultRecord:
    """A record of `method` with SR `srs` at N_o = 100..700 and SPL = 0.9 SR; a variant
    gets a training run (`minutes` budget, `ett_s`, `curve` as (time_s, iteration, sr))."""
    trained = method in VARIANTS
    levels = tuple(LevelResult(n, 100, sr, 0.9 * sr) for n, sr in zip(LEVELS, srs, strict=True))
    points = tuple(CurvePoint(t, i, s) for t, i, s in (curve or ((600.0, 10, 0.2), (1800.0, 30, 0.4)))) \
        if trained else ()
    return ResultRecord(
        method=method, job_id=job_id or f"e-{method}-{robot}-{seed}", adapt_job_id=f"a-{method}-{seed}" if trained else None,
        experiment_id=None,
        config=RunConfig(robot=robot, policy=f"a-{method}-{seed}" if trained else method,
                         variant=method if trained else None, seed=seed, minutes=minutes if trained else None,
                         iterations=30 if trained else None, num_envs=1024 if trained else None, threads=1),
        suite=suite, levels=levels, msr=sum(lv.sr for lv in levels) / 4, mspl=sum(lv.spl for lv in levels) / 4,
        ett_s=ett_s if trained else None, time_to_90_s=time_to_fraction(points), curve=points,
        expert=ExpertInfo("ge-velflow", "ab" * 32, "/x/ge-velflow.pt") if trained and method != "pure-rl" else None,
        git_commit="0123abcd", machine=MachineInfo(2, "2.13.0", "cpu", 1),
        spec={"evaluate": {"robot": robot, "policy": method, "suite": "paper", "seed": 0}, "adapt": None},
        exported_at="2026-12-15T17:00:00Z",
    )


@pytest.fixture
def write_records(tmp_path: Path) -> Callable[[Sequence[ResultRecord]], Path]:
    """Save records as files in a fresh folder (one per record); returns the folder."""

    def write(records: Sequence[ResultRecord]) -> Path:
        folder = tmp_path / "results"
        for r in records:
            r.save(folder / f"{r.job_id}.json")
        return folder

    return write


@pytest.fixture
def make() -> Callable[..., ResultRecord]:
    """`make_record` (this module) as a fixture."""
    return make_record
