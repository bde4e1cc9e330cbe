"""Decision-point modes report: two detours are found, a unimodal spread is not."""

from __future__ import annotations

import pytest
import torch

from cenav.errors import ConfigError
from cenav.expert.modes import decision_point_modes, decision_point_observation, dip_ratio
from cenav.models.encoder import EncoderParams
from cenav.models.expert import ExpertBatch
from cenav.models.regression import RegressionExpert, RegressionParams
from cenav.models.velflow import VelFlow, VelFlowParams

ENC = EncoderParams(channels=(4, 4, 4), hidden=32, embed_dim=32)


def test_scene_scan_sees_the_box_ahead_and_nothing_behind() -> None:
    scan, state = decision_point_observation()
    assert abs(float(scan[0, 0]) - 1.5) < 1e-4  # near face 1.5 m ahead
    assert float(scan[0, 72]) == 4.0  # behind: max range
    torch.testing.assert_close(state[0, :2], torch.tensor([1.0, 0.0]))
    assert float(state[0, 6]) == 4.0


def _fit(model: torch.nn.Module, steps: int) -> None:
    """Train on the decision-point observation: expert detours left or right (vy = ±1), each
    a Gaussian of std 0.05 around (0.8, ±1, ±0.8): a density with two separated modes. (Exact
    points would make the NLL unbounded, and the training's end state then hangs on float
    rounding: with point targets, seed 0 stopped separating the modes after a change that
    moved only the encoder's rounding.)"""
    scan, state = decision_point_observation()
    torch.manual_seed(0)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(steps):
        side = torch.randint(0, 2, (256,)).float() * 2 - 1
        action = torch.stack([torch.full((256,), 0.8), side, 0.8 * side], 1) + 0.05 * torch.randn(256, 3)
        loss = model.loss(ExpertBatch(scan.expand(256, -1), state.expand(256, -1), action))
        opt.zero_grad()
        loss.backward()
        opt.step()


def test_trained_flow_is_bimodal_and_regression_lies_between() -> None:
    torch.set_num_threads(1)
    # Seed the initial weights too: they would otherwise depend on the tests run before
    # (at lr 1e-3, 400 steps of 256 this tiny flow separated the modes for seeds 0-23, dip
    # ratio <= 0.24; seeds 0-7 also with the channels-first encoder of f73faf5).
    torch.manual_seed(0)
    flow = VelFlow(VelFlowParams(num_layers=4, hidden=32, encoder=ENC))
    reg = RegressionExpert(RegressionParams(hidden=32, depth=2, encoder=ENC))
    _fit(flow, 400)
    _fit(reg, 150)
    report = decision_point_modes(flow, n=256, seed=0, regression=reg)
    assert report.bimodal, report.to_dict()
    left, right = report.clusters
    assert left.centre[1] > 0.5 and right.centre[1] < -0.5
    assert report.regression_between is True


def test_untrained_flow_gaussian_is_not_called_bimodal() -> None:
    torch.manual_seed(0)
    report = decision_point_modes(VelFlow(VelFlowParams(num_layers=2, hidden=16, encoder=ENC)), n=512)
    assert min(c.weight for c in report.clusters) > 0.3  # symmetric split...
    assert not report.bimodal  # ...but no dip in the middle
    assert report.regression_between is None


def test_dip_ratio_separates_two_bumps_from_one() -> None:
    g = torch.Generator().manual_seed(0)
    two = torch.cat([torch.randn(500, generator=g) * 0.1 + 1, torch.randn(500, generator=g) * 0.1 - 1])
    one = torch.randn(1000, generator=g) * 0.6
    assert dip_ratio(two) < 0.2 and dip_ratio(one) > 0.8


def test_dwa_keeps_two_detours_only_where_it_must_brake_beside_a_narrow_box() -> None:
    """docs/DESIGN.md §3 "Decision point": at 1 m/s a 0.3 m box 0.8 m ahead leaves DWA
    braking and turning left or right with nothing in between; a 1 m box 1.5 m ahead does not
    (slow straight commands that stop short of it are kept)."""
    from cenav.expert.modes import DecisionPoint, kept_set_modes, two_modes

    narrow = kept_set_modes(DecisionPoint(obstacle_width=0.3, obstacle_distance=0.8))
    assert narrow["kept"] >= 10 and two_modes(narrow["left"], narrow["dip_ratio"]), narrow
    wide = kept_set_modes(DecisionPoint())
    assert not two_modes(wide["left"], wide["dip_ratio"]), wide
    with pytest.raises(ConfigError, match="goal must lie behind the box"):
        DecisionPoint(goal_distance=1.0).validate()
