"""The claim checks on crafted records: each verdict (holds, does not hold, not measured)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from cenav.results.claims import HOLDS, NOT_HOLD, NOT_MEASURED, Claim, check_claims, claim_line
from cenav.results.record import ResultRecord

Make = Callable[..., ResultRecord]


def _flat(make: Make, method: str, msr: float, **kw: object) -> ResultRecord:
    return make(method, (msr,) * 4, **kw)


def _claims(records: list[ResultRecord]) -> list[Claim]:
    return check_claims([(Path(r.job_id), r) for r in records])


def _verdict(claims: list[Claim], start: str) -> str:
    (c,) = [c for c in claims if c.claim.startswith(start)]
    return c.verdict


def test_cenav_beyond_pure_rl_noise_holds_fails_or_needs_two_seeds(make: Make) -> None:
    cenav = [_flat(make, "cenav", m, seed=s) for s, m in enumerate((0.6, 0.7, 0.5))]  # 0.6 ± 0.1
    apart = [_flat(make, "pure-rl", m, seed=s) for s, m in enumerate((0.2, 0.3, 0.1))]  # 0.2 ± 0.1
    close = [_flat(make, "pure-rl", m, seed=s) for s, m in enumerate((0.5, 0.6, 0.55))]  # 0.55 ± 0.05
    claims = _claims(cenav + apart)
    assert _verdict(claims, "cenav mSR > pure-rl") == HOLDS
    assert "difference +0.400, larger std 0.100" in claims[0].measured
    # t = 0.4 / sqrt(0.01/3 + 0.01/3) = 4.90 on 4 degrees of freedom: p = 0.008 (t tables:
    # 4.604 at p = 0.01, 5.598 at p = 0.005)
    assert "Welch's t 4.90, two-sided p 0.008" in claims[0].measured
    assert _verdict(_claims(cenav + close), "cenav mSR > pure-rl") == NOT_HOLD  # +0.05 < std 0.1
    assert _verdict(_claims(cenav[:1] + apart), "cenav mSR > pure-rl") == NOT_MEASURED  # one cenav seed


def test_the_ett_ratio_counts_a_never_reached_target_as_more_than_budget_over_ett(make: Make) -> None:
    cenav = _flat(make, "cenav", 0.6, curve=((600.0, 10, 0.3), (1800.0, 30, 0.4)), ett_s=1800.0)
    never = _flat(make, "pure-rl", 0.3, curve=((600.0, 10, 0.1), (1800.0, 30, 0.3)), ett_s=1800.0)
    early = _flat(make, "pure-rl", 0.3, curve=((600.0, 10, 0.45), (1800.0, 30, 0.3)), ett_s=1800.0)
    late = _flat(make, "pure-rl", 0.3, curve=((1800.0, 30, 0.2), (3600.0, 60, 0.4)), ett_s=3600.0, minutes=60.0)
    c = _claims([cenav, never])[1]
    assert c.verdict == HOLDS and c.measured.startswith("> 1.00x") and "8.7x" in c.paper
    c = _claims([cenav, early])[1]
    assert c.verdict == NOT_HOLD and c.measured.startswith("0.33x")  # 600 s / 1800 s
    assert _claims([cenav, late])[1].measured.startswith("2.00x")  # 3600 s / 1800 s
    assert _claims([cenav])[1].verdict == NOT_MEASURED


def test_the_ett_ratio_takes_pure_rl_from_the_longer_runs_when_given(make: Make) -> None:
    cenav = _flat(make, "cenav", 0.6, curve=((600.0, 10, 0.3), (1800.0, 30, 0.4)), ett_s=1800.0)
    short = _flat(make, "pure-rl", 0.3, curve=((600.0, 10, 0.45), (1800.0, 30, 0.3)), ett_s=1800.0)  # 600 s
    long = _flat(make, "pure-rl", 0.5, curve=((1800.0, 30, 0.2), (4500.0, 75, 0.4)), ett_s=5400.0, minutes=90.0)
    c = check_claims([(Path("c"), cenav), (Path("s"), short)], [(Path("l"), long)])[1]
    assert c.claim.endswith("(go2; pure-rl: the 1 run(s) of 90 min given for it)")
    assert c.verdict == HOLDS and c.measured.startswith("2.50x")  # 4500 s / 1800 s: the short run is not used


def test_the_ett_ratio_is_not_measured_across_validation_suites_or_precisions(make: Make) -> None:
    import dataclasses

    from cenav.results.record import MachineInfo

    cenav = _flat(make, "cenav", 0.6, curve=((600.0, 10, 0.3), (1800.0, 30, 0.4)))
    pure = _flat(make, "pure-rl", 0.3, curve=((600.0, 10, 0.1), (1800.0, 30, 0.3)))
    on_smoke = dataclasses.replace(pure, spec={**pure.spec, "adapt": {"validation_suite": "smoke"}})
    assert _claims([cenav, pure])[1].verdict == HOLDS  # specs without the field: both on "quick"
    c = _claims([cenav, on_smoke])[1]
    assert c.verdict == NOT_MEASURED and c.measured == "the runs differ in validation suite; compare runs of one kind"
    assert _claims([cenav, on_smoke])[2].verdict == HOLDS  # the paper-suite reading does not use the curves
    fp32 = dataclasses.replace(pure, machine=MachineInfo(2, "2.13.0", "cpu", 1, "AMD EPYC", False))
    bf16 = dataclasses.replace(cenav, machine=MachineInfo(2, "2.13.0", "cpu", 1, "Xeon", True))
    for c in _claims([bf16, fp32])[1:3]:
        assert c.verdict == NOT_MEASURED and "precision (fp32 and bf16 machines)" in c.measured, c
    assert _claims([cenav, fp32])[2].verdict == HOLDS  # a machine that did not record it counts as either


def test_the_ett_ratio_on_the_paper_suite_brackets_it_between_measured_budgets(make: Make) -> None:
    """Budgets 30 and 90 min of pure-rl against cenav's mSR 0.6 after 30 min."""
    cenav = [(Path("c"), _flat(make, "cenav", 0.6))]
    short_low, short_high = _flat(make, "pure-rl", 0.3), _flat(make, "pure-rl", 0.7)
    long_low = _flat(make, "pure-rl", 0.5, minutes=90.0, ett_s=5400.0)
    long_high = _flat(make, "pure-rl", 0.65, minutes=90.0, ett_s=5400.0)

    def on_suite(short: list[ResultRecord], long: list[ResultRecord]) -> Claim:
        (c,) = [c for c in check_claims(cenav + [(Path(r.job_id), r) for r in short],
                                        [(Path(f"l{i}"), r) for i, r in enumerate(long)] or None)
                if c.claim.startswith("ETT ratio on the paper suite")]
        return c

    c = on_suite([short_low], [])
    assert c.verdict == HOLDS and c.measured.startswith("> 1.00x (cenav 0.600 after 30 min (n=1); pure-rl 0.300 ")
    c = on_suite([short_low], [long_high])  # reached between 30 and 90 min
    assert c.verdict == HOLDS and c.measured.startswith("1.00x < ratio <= 3.00x"), c.measured
    assert "pure-rl 0.300 after 30 min (n=1), 0.650 after 90 min (n=1)" in c.measured
    c = on_suite([short_low], [long_low])
    assert c.verdict == HOLDS and c.measured.startswith("> 3.00x")
    c = on_suite([short_high], [long_low])  # pure-rl above cenav at equal budget
    assert c.verdict == NOT_HOLD and c.measured.startswith("<= 1.00x")
    c = on_suite([], [long_low])  # only a longer budget, and it falls short: the lower bound is 3
    assert c.verdict == HOLDS and c.measured.startswith("> 3.00x")
    c = on_suite([], [long_high])  # reached after 90 min, 30 min not measured: nothing known
    assert c.verdict == NOT_MEASURED and c.measured.startswith("<= 3.00x")
    assert on_suite([], []).verdict == NOT_MEASURED


def test_the_ablation_order_holds_breaks_or_waits_for_missing_rows(make: Make) -> None:
    rows = {"cenav": 0.6, "dp-rl": 0.5, "pure-rl": 0.2, "regr-rl": 0.1}
    ordered = [_flat(make, m, v) for m, v in rows.items()]
    assert _verdict(_claims(ordered), "cenav > dp-rl > pure-rl > regr-rl") == HOLDS
    swapped = [_flat(make, m, {**rows, "pure-rl": 0.55}[m]) for m in rows]  # pure-rl above dp-rl
    assert _verdict(_claims(swapped), "cenav > dp-rl > pure-rl > regr-rl") == NOT_HOLD
    no_dp = [r for r in ordered if r.method != "dp-rl"]
    assert _verdict(_claims(no_dp), "cenav > dp-rl > pure-rl > regr-rl") == NOT_MEASURED
    broken_no_dp = [_flat(make, "cenav", 0.1), _flat(make, "pure-rl", 0.2)]  # already contradicted
    assert _verdict(_claims(broken_no_dp), "cenav > dp-rl > pure-rl > regr-rl") == NOT_HOLD


def test_cenav_against_baselines_lambda_and_the_ge_only_pair(make: Make) -> None:
    base = [_flat(make, "cenav", 0.6), _flat(make, "dwa", 0.3), _flat(make, "bc", 0.0),
            _flat(make, "dp", 0.05), _flat(make, "navrl", 0.4), _flat(make, "lambda-0.5", 0.65),
            _flat(make, "ge-velflow", 0.1), _flat(make, "ge-regression", 0.0)]
    claims = _claims(base)
    assert _verdict(claims, "cenav > DWA, BC, DP and NavRL") == HOLDS
    assert _verdict(claims, "cenav > lambda-0.5") == NOT_HOLD
    assert _verdict(claims, "ge-velflow > ge-regression") == HOLDS
    assert _verdict(_claims(base[:3]), "cenav > DWA, BC, DP and NavRL") == NOT_MEASURED  # no DP, NavRL
    assert _verdict(_claims([]), "ge-velflow > ge-regression") == NOT_MEASURED


def test_each_robot_is_checked_against_its_table_3_row(make: Make) -> None:
    claims = _claims([_flat(make, "cenav", 0.85), _flat(make, "cenav", 0.5, robot="spot")])
    robots = [c for c in claims if c.claim.startswith("cenav mSR on ")]
    assert [c.verdict for c in robots] == [HOLDS, NOT_HOLD, NOT_MEASURED, NOT_MEASURED, NOT_MEASURED]
    assert robots[0].paper == "0.8575" and "-0.008 vs paper" in robots[0].measured
    assert claim_line(robots[1]).startswith("[does not hold] cenav mSR on spot vs Table 3 row 'Spot'")
    assert len(claims) == 7 + 5  # one line per claim (the ETT ratio read two ways), one per robot for Table 3
