"""The paper's claims checked against a folder of results files (issue 12, part 4).

Each claim gives one line: what was measured, the paper's value and a verdict, `holds`,
`does not hold` or `not measured` (a record it needs is missing). Every comparison uses
the mean mSR over the seeds (records) of a method on the `paper` suite; Tables 1 and 2 are
on go2. A claim whose measured part already contradicts it says `does not hold` even when
other parts are missing.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from cenav.results.paper import ROWS, paper_value, row
from cenav.results.record import ResultRecord, first_time_at
from cenav.results.tables import Stat, check_comparable, select, stat

__all__ = ["HOLDS", "NOT_HOLD", "NOT_MEASURED", "REPRODUCTION_TOLERANCE", "Claim", "check_claims",
           "claim_line"]

HOLDS, NOT_HOLD, NOT_MEASURED = "holds", "does not hold", "not measured"
# [mSR] a robot's CE-Nav mSR "holds against its Table 3 row" when it is at most this far
# below the paper's value (ours; the paper reports one number per robot, no spread)
REPRODUCTION_TOLERANCE = 0.05
_PAPER_ETT_RATIO = 52 / 6  # Table tab:ablation_results: ETT pure-rl 52 h / CE-Nav 6 h ≈ 8.7


@dataclass(frozen=True)
class Claim:
    """One checked claim: its statement, what was measured, the paper's value, the verdict."""

    claim: str
    measured: str
    paper: str
    verdict: str


def claim_line(c: Claim) -> str:
    """"[holds] cenav > pure-rl ...: measured ...; paper ..." on one line."""
    return f"[{c.verdict}] {c.claim}: measured {c.measured}; paper {c.paper}"


def _msr(records: Sequence[tuple[Path, ResultRecord]], method: str, robot: str = "go2") -> Stat | None:
    chosen = select(records, method, robot)
    check_comparable(chosen, f"claims, {method} on {robot}")
    return stat([r.msr for _, r in chosen])


def _show(name: str, s: Stat | None) -> str:
    if s is None:
        return f"{name} –"
    return f"{name} {s.mean:.3f}" + ("" if s.std is None else f" ± {s.std:.3f}") + f" (n={s.n})"


def _paper_msr(method: str, table: str = "ablation") -> float:
    value = paper_value(row(table, method), "msr")
    assert value is not None  # every row of Tables 1-3 has an mSR
    return value


def _ordered(records: Sequence[tuple[Path, ResultRecord]], methods: Sequence[str], table: str) -> Claim:
    """Claim "m0 > m1 > ...": holds when every measured neighbour pair is ordered so and
    all are measured; does not hold when a measured pair (missing ones skipped) is not."""
    stats = {m: _msr(records, m) for m in methods}
    present = [m for m in methods if stats[m] is not None]
    broken = any(stats[a].mean <= stats[b].mean for a, b in itertools.pairwise(present))  # type: ignore[union-attr]
    verdict = NOT_HOLD if broken else NOT_MEASURED if len(present) < len(methods) else HOLDS
    measured = ", ".join(_show(m, stats[m]) for m in methods)
    paper = " > ".join(f"{m} {_paper_msr(m, table):.4g}" for m in methods)
    return Claim(" > ".join(methods) + " (mSR, go2)", measured, paper, verdict)


def _beats_all(records: Sequence[tuple[Path, ResultRecord]], others: Sequence[str], table: str,
               claim: str) -> Claim:
    """Claim "cenav > each of `others`" (mSR, go2)."""
    ours = _msr(records, "cenav")
    stats = {m: _msr(records, m) for m in others}
    measured = ", ".join([_show("cenav", ours), *(_show(m, stats[m]) for m in others)])
    paper = ", ".join(f"{m} {_paper_msr(m, table):.4g}" for m in ("cenav", *others))
    if ours is None:
        return Claim(claim, measured, paper, NOT_MEASURED)
    present = [m for m in others if stats[m] is not None]
    if any(stats[m].mean >= ours.mean for m in present):  # type: ignore[union-attr]
        return Claim(claim, measured, paper, NOT_HOLD)
    return Claim(claim, measured, paper, HOLDS if len(present) == len(others) else NOT_MEASURED)


def _beyond_noise(records: Sequence[tuple[Path, ResultRecord]]) -> Claim:
    """cenav mSR > pure-rl mSR by more than the larger of the two seed standard deviations."""
    claim = "cenav mSR > pure-rl mSR by more than the larger seed std (go2, equal budget)"
    a, b = _msr(records, "cenav"), _msr(records, "pure-rl")
    paper = f"cenav {_paper_msr('cenav'):.4g} vs pure-rl {_paper_msr('pure-rl'):.4g}"
    measured = f"{_show('cenav', a)} vs {_show('pure-rl', b)}"
    if a is None or b is None or a.std is None or b.std is None:
        return Claim(claim, measured + " (needs >= 2 seeds of each)", paper, NOT_MEASURED)
    check_comparable(select(records, "cenav", "go2") + select(records, "pure-rl", "go2"), "claims, cenav vs pure-rl",
                     same_expert=False)
    margin = max(a.std, b.std)
    diff = a.mean - b.mean
    measured += f": difference {diff:+.3f}, larger std {margin:.3f}"
    if a.std > 0 or b.std > 0:  # the verdict is the rule; the test says how sure it is
        welch_t, p_value = _welch([r.msr for _, r in select(records, "cenav", "go2")],
                                  [r.msr for _, r in select(records, "pure-rl", "go2")])
        measured += f"; Welch's t {welch_t:.2f}, two-sided p {p_value:.2g}"
    return Claim(claim, measured, paper, HOLDS if diff > margin else NOT_HOLD)


def _welch(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Welch's unequal-variance t-test of mean(a) = mean(b): (t, two-sided p), with
    t = (ā − b̄) / sqrt(s_a²/n_a + s_b²/n_b) and Welch–Satterthwaite degrees of freedom."""
    from scipy import stats

    result = stats.ttest_ind(a, b, equal_var=False)
    return float(result.statistic), float(result.pvalue)


def _ett_ratio(records: Sequence[tuple[Path, ResultRecord]],
               long_runs: Sequence[tuple[Path, ResultRecord]] | None = None) -> Claim:
    """The ETT ratio: the training wall-clock at which pure-rl's validation SR first reaches
    cenav's final validation SR, divided by cenav's ETT (means over seeds). A pure-rl run
    that never reaches it counts with its whole budget, and the ratio is printed as
    "> budget / ETT" (a lower bound). Holds when the ratio is > 1 (pure-rl needs longer;
    with a run that never got there: when the lower bound is >= 1).

    `long_runs`: records of pure-rl runs with a longer budget than Table 1's (a separate
    folder, e.g. results/ett/), used instead of `records`' pure-rl runs; cenav's come from
    `records`. Curves on different validation suites are not compared (not measured).
    """
    paper = f"{_PAPER_ETT_RATIO:.1f}x (ETT 52 h / 6 h)"
    ours = [r for _, r in select(records, "cenav", "go2") if r.curve and r.ett_s]
    chosen = select(records if long_runs is None else long_runs, "pure-rl", "go2")
    theirs = [r for _, r in chosen if r.curve and r.ett_s]
    claim = "ETT ratio: time for pure-rl's val SR to reach cenav's final val SR / cenav ETT (go2"
    if long_runs is not None:
        _check_each_budget(chosen, "claims, the ETT ratio's pure-rl runs")
        claim += f"; pure-rl: the {len(theirs)} run(s) of {_budgets(theirs)} given for it"
    claim += ")"
    if not ours or not theirs:
        return Claim(claim, f"needs cenav and pure-rl runs with validation curves "
                            f"(have {len(ours)} and {len(theirs)})", paper, NOT_MEASURED)
    if mixed := _mixed_conditions([*ours, *theirs], curves=True):
        return Claim(claim, f"the runs differ in {mixed}; compare runs of one kind", paper, NOT_MEASURED)
    target = sum(r.final_val_sr or 0.0 for r in ours) / len(ours)
    ett = sum(r.ett_s or 0.0 for r in ours) / len(ours)
    times = [first_time_at(r.curve, target) for r in theirs]
    reached = [t for t in times if t is not None]
    bound = sum(t if t is not None else (r.ett_s or 0.0) for t, r in zip(times, theirs, strict=True)) / len(theirs)
    ratio = bound / ett
    if len(reached) == len(times):
        shown = f"{ratio:.2f}x (target val SR {target:.3f}, reached after {bound:.0f} s; cenav ETT {ett:.0f} s)"
        return Claim(claim, shown, paper, HOLDS if ratio > 1.0 else NOT_HOLD)
    # some run never reached the target: the true ratio is > the bound, known to be > 1 only if bound >= 1
    shown = (f"> {ratio:.2f}x (pure-rl did not reach val SR {target:.3f} in {len(times) - len(reached)} of "
             f"{len(times)} runs; cenav ETT {ett:.0f} s)")
    return Claim(claim, shown, paper, HOLDS if ratio >= 1.0 else NOT_MEASURED)


def _budgets(runs: Sequence[ResultRecord]) -> str:
    """"90 min" (or "60/90 min") of the runs' training budgets."""
    minutes = sorted({r.config.minutes for r in runs if r.config.minutes is not None})
    return "/".join(f"{m:g}" for m in minutes) + " min" if minutes else "no minutes budget"


def _check_each_budget(chosen: Sequence[tuple[Path, ResultRecord]], what: str) -> None:
    """`check_comparable` within each training budget: runs of several budgets are what the
    ETT ratio compares, but one budget's runs must share suite, episodes and expert."""
    by_budget: dict[float | None, list[tuple[Path, ResultRecord]]] = {}
    for p, r in chosen:
        by_budget.setdefault(r.config.minutes, []).append((p, r))
    for group in by_budget.values():
        check_comparable(group, what)


def _mixed_conditions(runs: Sequence[ResultRecord], curves: bool) -> str:
    """What the runs compared by an ETT ratio differ in, "" when nothing: the paper suite's
    checksum, the validation suite of their curves (with `curves`; a spec before the field
    existed validated on "quick"), their threads, and fp32 against bf16 (a machine that did
    not record it counts as either). A minutes budget buys ~3x the iterations in bf16."""
    keys: list[tuple[str, Callable[[ResultRecord], object]]] = [
        ("suite checksum", lambda r: r.suite.checksum), ("threads per run", lambda r: r.machine.threads)]
    if curves:
        keys.append(("validation suite", lambda r: (r.spec.get("adapt") or {}).get("validation_suite", "quick")))
    differ = [name for name, key in keys if len({key(r) for r in runs}) > 1]
    if len({r.machine.native_bf16 for r in runs} - {None}) > 1:
        differ.append("precision (fp32 and bf16 machines)")
    return ", ".join(differ)


def _ett_ratio_on_suite(records: Sequence[tuple[Path, ResultRecord]],
                        long_runs: Sequence[tuple[Path, ResultRecord]] | None) -> Claim:
    """The ETT ratio read on the paper suite instead of the validation curve: pure-rl's mSR
    after each budget measured (Table 1's, and `long_runs`' longer ones), against cenav's
    mSR after its budget B_c. With pure-rl budgets B_1 < B_2 < ... [min] and B_k the first
    whose mean pure-rl mSR reaches cenav's, the ratio lies in (B_{k-1}, B_k] / B_c; none
    reaching it gives "> B_last / B_c". Holds when the lower bound is >= 1 (pure-rl with
    cenav's budget or more falls short), does not hold when pure-rl reaches cenav's mSR with
    a budget <= B_c, and is not measured otherwise (no budget <= B_c measured). Minutes
    budgets only. Ours (docs/DESIGN.md §3, "The ETT ratio read on the paper suite too"): a
    validation point is 40 episodes (binomial std ~0.08 at SR 0.5), and pure-rl's curve peaks
    early and falls, so its first crossing measures that peak; the paper suite's 400
    episodes after the whole budget measure the policy each budget buys."""
    claim = "ETT ratio on the paper suite: budget at which pure-rl's mSR reaches cenav's / cenav's budget (go2)"
    paper = f"{_PAPER_ETT_RATIO:.1f}x (ETT 52 h / 6 h)"
    mine = select(records, "cenav", "go2")
    check_comparable(mine, "claims, cenav on go2")
    both = select(records, "pure-rl", "go2") + select(long_runs or [], "pure-rl", "go2")
    _check_each_budget(both, "claims, pure-rl on go2")
    ours = [r for _, r in mine if r.config.minutes]
    pure = [r for _, r in both if r.config.minutes]
    if not ours or not pure:
        return Claim(claim, f"needs cenav and pure-rl runs with minutes budgets (have {len(ours)} and "
                            f"{len(pure)})", paper, NOT_MEASURED)
    if mixed := _mixed_conditions([*ours, *pure], curves=False):
        return Claim(claim, f"the runs differ in {mixed}; compare runs of one kind", paper, NOT_MEASURED)
    budget = ours[0].config.minutes or 0.0  # one budget: check_comparable above
    target = sum(r.msr for r in ours) / len(ours)
    groups: dict[float, list[float]] = {}
    for r in pure:
        groups.setdefault(r.config.minutes or 0.0, []).append(r.msr)
    measured = (f"cenav {target:.3f} after {budget:g} min (n={len(ours)}); pure-rl "
                + ", ".join(f"{sum(v) / len(v):.3f} after {b:g} min (n={len(v)})" for b, v in sorted(groups.items())))
    below = 0.0
    for b, values in sorted(groups.items()):
        if sum(values) / len(values) >= target:
            ratio = f"{below / budget:.2f}x < ratio <= {b / budget:.2f}x" if below else f"<= {b / budget:.2f}x"
            verdict = HOLDS if below >= budget else NOT_HOLD if b <= budget else NOT_MEASURED
            return Claim(claim, f"{ratio} ({measured})", paper, verdict)
        below = b
    return Claim(claim, f"> {below / budget:.2f}x ({measured})", paper,
                 HOLDS if below >= budget else NOT_MEASURED)


def _robot_rows(records: Sequence[tuple[Path, ResultRecord]]) -> list[Claim]:
    out = []
    for prow in ROWS["cross"]:
        s = _msr(records, "cenav", prow.robot)
        ref = prow.values["msr"]
        assert ref is not None
        claim = f"cenav mSR on {prow.robot} vs Table 3 row {prow.label!r} (holds: >= paper - {REPRODUCTION_TOLERANCE})"
        if s is None:
            out.append(Claim(claim, _show("cenav", s), f"{ref:.4g}", NOT_MEASURED))
            continue
        verdict = HOLDS if s.mean >= ref - REPRODUCTION_TOLERANCE else NOT_HOLD
        out.append(Claim(claim, f"{_show('cenav', s)}, {s.mean - ref:+.3f} vs paper", f"{ref:.4g}", verdict))
    return out


def check_claims(records: Sequence[tuple[Path, ResultRecord]],
                 long_runs: Sequence[tuple[Path, ResultRecord]] | None = None) -> list[Claim]:
    """Every claim of issue 12 part 4, in its order (one per robot for Table 3); `long_runs`:
    the ETT ratio's pure-rl runs with a longer budget, when given (see `_ett_ratio`)."""
    return [
        _beyond_noise(records),
        _ett_ratio(records, long_runs),
        _ett_ratio_on_suite(records, long_runs),
        _ordered(records, ("cenav", "dp-rl", "pure-rl", "regr-rl"), "ablation"),
        _ordered(records, ("cenav", "lambda-0.5"), "ablation"),
        _beats_all(records, ("dwa", "bc", "dp", "navrl"), "main", "cenav > DWA, BC, DP and NavRL (mSR, go2)"),
        _ordered(records, ("ge-velflow", "ge-regression"), "ablation"),
        *_robot_rows(records),
    ]
