"""Success rate and SPL (paper "Evaluation Metrics"; Anderson et al. 2018)."""

from __future__ import annotations

import math

import pytest

from cenav.eval.metrics import metrics_dict, spl, success_rate, summarise_levels


def test_spl_matches_a_worked_example_by_hand() -> None:
    # Four episodes, shortest paths ℓ and travelled lengths p [m]:
    #   1: success, ℓ=10, p=12.5 -> 10/12.5 = 0.8
    #   2: success, ℓ=8,  p=8    -> 1.0
    #   3: failure, ℓ=5,  p=2    -> 0 (failures count 0 whatever they travelled)
    #   4: success, ℓ=6,  p=5    -> 6/max(5, 6) = 1.0 (p < ℓ is clipped: no bonus)
    # SPL = (0.8 + 1.0 + 0 + 1.0) / 4 = 0.7
    got = spl([True, True, False, True], [10.0, 8.0, 5.0, 6.0], [12.5, 8.0, 2.0, 5.0])
    assert got == pytest.approx(0.7, abs=1e-12)


def test_success_rate_is_the_fraction_of_successes() -> None:
    assert success_rate([True, False, False, True]) == pytest.approx(0.5)
    assert math.isnan(success_rate([]))


def test_spl_of_a_zero_length_failure_is_zero_not_nan() -> None:
    assert spl([False], [0.0], [0.0]) == 0.0


def test_levels_and_means_are_named_per_obstacle_count() -> None:
    level = [0, 0, 1, 1]
    levels = summarise_levels(
        level,
        (100, 700),
        success=[True, False, True, True],
        collision=[False, True, False, False],
        shortest=[10.0, 10.0, 4.0, 6.0],
        path_length=[20.0, 3.0, 4.0, 12.0],
    )
    assert [lv.episodes for lv in levels] == [2, 2]
    assert (levels[0].collisions, levels[0].timeouts) == (1, 0)
    m = metrics_dict(levels)
    assert m["sr_no100"] == pytest.approx(0.5)
    assert m["spl_no100"] == pytest.approx((0.5 + 0.0) / 2)
    assert m["sr_no700"] == pytest.approx(1.0)
    assert m["spl_no700"] == pytest.approx((1.0 + 0.5) / 2)
    assert m["msr"] == pytest.approx(0.75)
    assert m["mspl"] == pytest.approx((0.25 + 0.75) / 2)
