"""Validation of a refiner during and after stage 2, through the evaluation suites."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

from cenav.policy import Policy
from cenav.reporting import NullReporter, Reporter

if TYPE_CHECKING:
    from cenav.eval.suite import Suite

__all__ = ["evaluate_final", "validate_policy"]


def _evaluate(policy: Policy, robot: str, suite_name: str, reporter: Reporter, device: str,
              seed: int = 0) -> dict[str, float]:
    from cenav.eval.runner import evaluate

    report = evaluate(policy, robot, _suite(suite_name), device=device, seed=seed, reporter=reporter,
                      keep_trajectories=False, policy_name="refiner")
    return {k: float(v) for k, v in report.metrics.items()}


@functools.lru_cache(maxsize=4)
def _suite(name: str) -> "Suite":  # noqa: UP037
    from cenav.eval.suite import get_suite

    return get_suite(name)


class _StopOnly(NullReporter):
    """Forwards only cancellation requests (validation must not log the run's metrics)."""

    def __init__(self, outer: Reporter | None) -> None:
        self.outer = outer

    def should_stop(self) -> bool:
        return self.outer is not None and self.outer.should_stop()


def validate_policy(policy: Policy, robot: str, suite_name: str = "quick", seed: int = 0,
                    device: str = "cpu", reporter: Reporter | None = None) -> dict[str, float]:
    """Mean SR and SPL over the suite's levels: {"sr": msr, "spl": mspl}.

    Only `reporter.should_stop()` is consulted (raises `cenav.reporting.Cancelled`)."""
    m = _evaluate(policy, robot, suite_name, _StopOnly(reporter), device, seed)
    return {"sr": m["msr"], "spl": m["mspl"]}


def evaluate_final(policy: Policy, robot: str, suite_name: str, reporter: Reporter,
                   device: str = "cpu") -> dict[str, float]:
    """All metrics of the suite, prefixed "final/" (e.g. "final/msr", "final/sr_no100")."""
    return {f"final/{k}": v for k, v in _evaluate(policy, robot, suite_name, reporter, device).items()}
