"""λ curriculum and embodiment scale with the paper's numbers (§3.4.2, app:scale)."""

import math

import pytest
import torch

from cenav.embodiments.plant import VelocityLimits
from cenav.errors import ConfigError
from cenav.rl.guidance import LambdaSchedule, guidance_loss, guidance_scale


def test_lambda_schedule_reproduces_paper_curriculum():
    lam = LambdaSchedule()
    assert lam(0) == 0.5
    assert lam(1000) == 0.5
    assert lam(3000) == pytest.approx(0.5 * 0.1**0.5)
    assert lam(5000) == pytest.approx(0.05)
    assert lam(9000) == pytest.approx(0.05)
    assert lam(2000) < lam(1500) < lam(1001) <= 0.5


def test_budget_schedule_keeps_paper_breakpoints_for_long_runs_and_scales_short_ones():
    assert LambdaSchedule.for_budget(20_000) == LambdaSchedule()
    short = LambdaSchedule.for_budget(200)
    assert (short.decay_start, short.decay_end) == (20, 100)
    assert short(20) == 0.5 and short(60) == pytest.approx(0.5 * 0.1**0.5)
    assert short(150) == pytest.approx(0.05)


def test_static_schedule_is_constant():
    lam = LambdaSchedule.static(0.5)
    assert [lam(i) for i in (0, 1000, 3000, 10_000)] == [0.5] * 4


def test_bad_schedules_raise_config_error():
    with pytest.raises(ConfigError):
        LambdaSchedule.for_budget(0)
    with pytest.raises(ConfigError):
        LambdaSchedule(decay_start=10, decay_end=5)


def test_scale_for_go2_limits_is_most_conservative_axis_ratio():
    from cenav.embodiments.profiles import get_profile

    lim = get_profile("go2").limits
    expected = min(lim.vx / 1.5, lim.vy / 1.5, lim.vyaw / 1.57)
    assert guidance_scale(lim) == pytest.approx(expected)


def test_scale_worked_example():
    # v_emb = (1.0, 0.6, 2.0): ratios (0.667, 0.4, 1.27) -> 0.4 (app:scale).
    assert guidance_scale(VelocityLimits(1.0, 0.6, 2.0)) == pytest.approx(0.4)
    assert guidance_scale(VelocityLimits(1.5, 1.5, 1.57)) == pytest.approx(1.0)
    # scaled expert maximum never exceeds the robot on any axis
    lim = VelocityLimits(1.0, 0.6, 2.0)
    assert 1.5 * guidance_scale(lim) <= min(lim.vx, lim.vy) + 1e-9
    assert math.isclose(guidance_scale(VelocityLimits(3.0, 3.0, 3.14)), 2.0)


def test_guidance_loss_is_squared_error_to_scaled_reference():
    mean = torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 1.0]])
    ref = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    # env0: (0.5 - 0.5*1)^2 = 0; env1: 1^2 = 1 -> mean 0.5
    assert float(guidance_loss(mean, ref, scale=0.5)) == pytest.approx(0.5)


def test_scale_of_a_min_max_range_uses_its_largest_magnitude_and_skips_absent_axes():
    # differential drive: vx in [-0.5, 1.0] -> 1.0 / 1.5; vy absent; vyaw 1.2 / 1.57
    diff = VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=1.2)
    assert guidance_scale(diff) == pytest.approx(min(1.0 / 1.5, 1.2 / 1.57))
    # a zero axis would have zeroed the guidance; a faster reverse counts as the magnitude
    assert guidance_scale(VelocityLimits(vx=(-1.5, 0.75), vy=0.0, vyaw=1.57)) == pytest.approx(1.0)
    # today's scalar profiles keep the paper's value
    for lim in (VelocityLimits(1.0, 0.6, 2.0), VelocityLimits(1.5, 1.5, 1.57)):
        assert guidance_scale(lim) == min(lim.vx / 1.5, lim.vy / 1.5, lim.vyaw / 1.57)


def test_guidance_target_is_clipped_to_the_robot_range():
    diff = VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=1.0)
    bounds = torch.stack(diff.bounds())
    ref = torch.tensor([[-1.5, 0.8, 0.5]])  # the expert reverses and strafes
    # target clip(0.5 * ref) = (-0.5, 0, 0.25): a mean command there costs nothing
    assert float(guidance_loss(torch.tensor([[-0.5, 0.0, 0.25]]), ref, 0.5, bounds)) == 0.0
    assert float(guidance_loss(torch.tensor([[-0.5, 0.0, 0.25]]), ref, 0.5)) == pytest.approx(0.25**2 + 0.4**2)
    # inside a symmetric range the clip changes nothing
    sym = torch.stack(VelocityLimits(1.5, 1.5, 1.57).bounds())
    mean, ref = torch.randn(16, 3), (torch.rand(16, 3) * 2 - 1) * torch.tensor([1.5, 1.5, 1.57])
    assert torch.equal(guidance_loss(mean, ref, 1.0, sym), guidance_loss(mean, ref, 1.0))
