"""Benchmark suites: fixed, checksummed forests and start–goal pairs (paper §4)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cenav.errors import ConfigError
from cenav.eval.suite import (
    SUITES,
    generate_level_pairs,
    generate_suite,
    get_suite,
    passable,
    suite_worlds,
)

PAPER_CHECKSUM = "6509ee6069fb7e282ab8329dd17a0666dd5a757b41813793c332f7b2c441af92"
PAPER_V1_CHECKSUM = "3b6fc596a6b4fb43a73362b1760b23d58b1f506d52054a476fb4cc632c54ea4f"


def test_paper_suite_v2_is_pinned_by_its_checksum() -> None:
    suite = get_suite("paper")
    assert (suite.name, suite.version) == ("paper", 2)
    assert suite.checksum == PAPER_CHECKSUM
    assert suite.levels == (100, 300, 500, 700) and suite.size == 40.0
    assert suite.num_pairs == 400 and suite.pair_radius == 0.35 and suite.agent_radius == 0.2
    assert np.bincount(suite.level).tolist() == [100, 100, 100, 100]


def test_paper_v1_stays_loadable_under_its_own_name() -> None:
    v1 = get_suite("paper-v1")
    assert (v1.name, v1.version, v1.size, v1.checksum) == ("paper", 1, 20.0, PAPER_V1_CHECKSUM)


def test_every_paper_pair_is_passable_for_a_035_m_disc_recomputed() -> None:
    suite = get_suite("paper")
    world = suite.world()
    for w in range(len(suite.levels)):
        sel = suite.level == w
        assert passable(world, w, suite.start[sel], suite.goal[sel], 0.35).all()


def test_passability_test_can_fail_v1_dense_levels_are_closed_to_a_035_m_disc() -> None:
    v1 = get_suite("paper-v1")
    sel = v1.level == 3
    assert not passable(v1.world(), 3, v1.start[sel], v1.goal[sel], 0.35).any()


@pytest.mark.parametrize("name", ["paper", "paper-v1"])
def test_paper_pairs_are_far_apart_free_and_have_finite_shortest_paths(name: str) -> None:
    suite = get_suite(name)
    d = np.linalg.norm(suite.goal - suite.start, axis=1)
    assert (d >= 10.0).all()
    assert np.isfinite(suite.shortest).all() and (suite.shortest >= d - 0.11).all()
    world = suite.world()
    lv = torch.from_numpy(suite.level)
    for pts in (suite.start, suite.goal):
        assert not bool(world.collides(torch.from_numpy(pts), 0.4, lv).any())
    # the density grades the levels: ℓ / straight-line distance grows with N_o
    detour = [float(np.mean(suite.shortest[suite.level == i] / d[suite.level == i])) for i in range(4)]
    assert detour == sorted(detour)


def test_regenerating_the_smoke_suite_reproduces_the_cached_one_bit_for_bit() -> None:
    cached = get_suite("smoke")
    fresh = generate_suite(SUITES["smoke"])
    assert fresh.checksum == cached.checksum
    assert np.array_equal(fresh.boxes, cached.boxes) and np.array_equal(fresh.start, cached.start)
    assert np.allclose(fresh.shortest, cached.shortest)


@pytest.mark.slow
def test_regenerating_the_paper_suite_reproduces_the_cache_boxes_and_its_densest_level() -> None:
    """Every level's boxes, and the pairs and ℓ_i of N_o = 700, where rejection sampling and
    the passability test reject the most (a level's generator is seeded by its index alone,
    so one level stands for the suite: all four took 94 s under the parallel suite)."""
    spec, cached = SUITES["paper"], get_suite("paper")
    world = suite_worlds(spec)
    assert np.array_equal(world.boxes.numpy(), cached.boxes)
    dense = len(spec.levels) - 1
    start, goal, shortest = generate_level_pairs(spec, world, dense)
    sel = cached.level == dense
    assert np.array_equal(start, cached.start[sel]) and np.array_equal(goal, cached.goal[sel])
    assert np.array_equal(shortest, cached.shortest[sel])


def test_unknown_suite_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown suite"):
        get_suite("nope")


def test_first_pairs_keeps_the_first_n_pairs_of_every_level_in_suite_order() -> None:
    suite = get_suite("paper")
    cut = suite.first_pairs(3)
    assert np.bincount(cut.level).tolist() == [3, 3, 3, 3]
    for lv in range(4):
        first = np.flatnonzero(suite.level == lv)[:3]
        np.testing.assert_array_equal(cut.start[cut.level == lv], suite.start[first])
        np.testing.assert_array_equal(cut.shortest[cut.level == lv], suite.shortest[first])
    assert cut.checksum != suite.checksum and cut.name == suite.name
    assert suite.first_pairs(1000).checksum == suite.checksum  # more than a level holds: all of it
    with pytest.raises(ConfigError, match="pairs per level must be >= 1"):
        suite.first_pairs(0)


def test_a_robot_wider_than_the_pairs_selection_is_warned_about_by_name_or_suite() -> None:
    from cenav.eval.suite import radius_warning

    assert radius_warning("paper", 0.35) is None and radius_warning("paper", 0.30) is None
    said = radius_warning("paper", 0.40)
    assert said is not None and said.startswith("robot radius 0.40 m is wider than the 0.35 m disc the paper suite's")
    assert radius_warning("smoke", 0.25) is not None  # v1-style: selected for the 0.2 m agent
    assert radius_warning("my-suite.json", 9.0) is None  # a file: `suite check` loads it
    assert radius_warning(get_suite("smoke"), 0.25) == radius_warning("smoke", 0.25)
