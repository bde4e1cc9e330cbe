"""Refiner networks: Beta action scaling (eq. eq:action_scale) and gradients."""

import pytest
import torch

from cenav.embodiments.plant import VelocityLimits
from cenav.errors import ConfigError
from cenav.rl.refiner import ActorCritic, RefinerParams, scale_action, unscale_action

LIM = VelocityLimits(1.0, 0.5, 1.2)


def test_action_scale_maps_unit_box_onto_velocity_limits():
    lim = LIM.as_tensor()
    v = scale_action(torch.tensor([[0.0, 0.5, 1.0], [1.0, 0.0, 0.5]]), lim)
    torch.testing.assert_close(v, torch.tensor([[-1.0, 0.0, 1.2], [1.0, -0.5, 0.0]]))
    x = torch.rand(10, 3)
    torch.testing.assert_close(unscale_action(scale_action(x, lim), lim), x)


def test_sampled_commands_stay_within_limits_and_mean_starts_near_zero():
    torch.manual_seed(0)
    model = ActorCritic(LIM)
    scan, state, ref = torch.rand(64, 144) * 4, torch.randn(64, 7), torch.randn(64, 3)
    v_norm, logp, value = model.act(scan, state, ref)
    cmd = scale_action(v_norm, model.limits)
    assert (cmd.abs() <= LIM.as_tensor() + 1e-6).all()
    assert logp.shape == (64,) and value.shape == (64,)
    assert model.mean_command(scan, state, ref).abs().max() < 0.05


def test_gradients_reach_every_parameter_with_and_without_reference():
    for use_ref in (True, False):
        model = ActorCritic(LIM, RefinerParams(use_reference=use_ref))
        scan, state = torch.rand(8, 144) * 4, torch.randn(8, 7)
        ref = torch.randn(8, 3) if use_ref else None
        g = model.guided_state(scan, state, ref)
        loss = model.distribution_from(g).entropy().sum() + model.value_from(g).sum()
        loss.backward()
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in model.parameters())


def test_param_groups_carry_paper_learning_rates():
    groups = ActorCritic(LIM).param_groups(5e-4, 1e-3, 1e-3)
    assert {g["name"]: g["lr"] for g in groups} == {"actor": 5e-4, "critic": 1e-3, "encoder": 1e-3}
    n = sum(len(g["params"]) for g in groups)
    assert n == len(list(ActorCritic(LIM).parameters()))


# A differential-drive base: reverses at 0.5 m/s, drives at 1.0 m/s, cannot strafe.
DIFF_DRIVE = VelocityLimits(vx=(-0.5, 1.0), vy=0.0, vyaw=(-1.0, 1.0))


def test_action_range_is_lo_plus_span_times_v_norm_on_an_asymmetric_range():
    bounds = torch.stack(DIFF_DRIVE.bounds())  # (2, 3) [lower; upper]
    v = scale_action(torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.5, 0.3, 0.25]]), bounds)
    # v = lo + (hi - lo) v_norm: vx -0.5 + 1.5 v_norm, vy always 0, vyaw -1 + 2 v_norm
    torch.testing.assert_close(v, torch.tensor([[-0.5, 0.0, -1.0], [1.0, 0.0, 1.0], [0.25, 0.0, -0.5]]))
    x = torch.rand(10, 3)
    back = unscale_action(scale_action(x, bounds), bounds)
    torch.testing.assert_close(back[:, [0, 2]], x[:, [0, 2]])
    assert bool((back[:, 1] == 0.5).all())  # the absent axis has one command, any v_norm gives it


def test_a_symmetric_range_reproduces_eq_action_scale_exactly():
    v_norm = torch.rand(100, 3)
    assert torch.equal(scale_action(v_norm, torch.stack(LIM.bounds())), LIM.as_tensor() * (2.0 * v_norm - 1.0))


def test_refiner_commands_of_a_differential_drive_base_stay_in_its_range():
    torch.manual_seed(0)
    model = ActorCritic(DIFF_DRIVE)
    assert torch.equal(model.limits, torch.tensor([[-0.5, 0.0, -1.0], [1.0, 0.0, 1.0]]))
    scan, state, ref = torch.rand(256, 144) * 4, torch.randn(256, 7), torch.randn(256, 3)
    v_norm, _, _ = model.act(scan, state, ref)
    cmd = scale_action(v_norm, model.limits)
    assert float(cmd[:, 0].min()) >= -0.5 and float(cmd[:, 0].max()) <= 1.0
    assert bool((cmd[:, 1] == 0).all())
    assert float(cmd[:, 0].min()) < -0.2 and float(cmd[:, 0].max()) > 0.7  # the range is used
    mean = model.mean_command(scan, state, ref)
    assert bool((mean[:, 1] == 0).all())
    # the initial Beta mean v_norm = 1/2 sits at the centre of the range, 0.25 m/s forward
    torch.testing.assert_close(mean[:, 0], torch.full((256,), 0.25), atol=0.03, rtol=0)


def test_a_checkpoint_of_symmetric_limits_written_before_ranges_still_loads():
    old = ActorCritic(LIM).state_dict()
    old["limits"] = LIM.as_tensor()  # the (3,) V_lim buffer of earlier checkpoints
    model = ActorCritic(LIM)
    model.load_state_dict(old)
    assert torch.equal(model.limits, torch.tensor([[-1.0, -0.5, -1.2], [1.0, 0.5, 1.2]]))


def test_an_absent_axis_is_not_part_of_the_action_density_or_entropy():
    torch.manual_seed(0)
    model = ActorCritic(DIFF_DRIVE)
    scan, state, ref = torch.rand(32, 144) * 4, torch.randn(32, 7), torch.randn(32, 3)
    dist = model.distribution_from(model.guided_state(scan, state, ref))
    v_norm = torch.rand(32, 3).clamp(0.01, 0.99)
    other = v_norm.clone()
    other[:, 1] = torch.rand(32).clamp(0.01, 0.99)  # another vy: the same command, vy = 0
    torch.testing.assert_close(model.log_prob(dist, v_norm), model.log_prob(dist, other))
    full = dist.log_prob(v_norm)
    torch.testing.assert_close(model.log_prob(dist, v_norm), full[:, 0] + full[:, 2])
    torch.testing.assert_close(model.entropy(dist), dist.entropy()[:, [0, 2]].sum(-1))
    # a robot with every axis keeps the plain sum, bit for bit
    sym = ActorCritic(LIM)
    d = sym.distribution_from(sym.guided_state(scan, state, ref))
    assert torch.equal(sym.log_prob(d, v_norm), d.log_prob(v_norm).sum(-1))


def test_a_diverged_actor_raises_instead_of_sampling_nan_commands():
    """The Beta runs without torch.distributions' argument checks; the one finiteness check
    kept in their place stops a NaN actor output before it becomes a command."""
    model = ActorCritic(VelocityLimits(1.0, 0.5, 1.0))
    scan, state, v_ref = torch.rand(4, 144) * 4, torch.randn(4, 7), torch.zeros(4, 3)
    model.act(scan, state, v_ref)  # finite: fine
    with torch.no_grad():
        model.actor[-1].bias.fill_(float("nan"))
    with pytest.raises(FloatingPointError, match="not finite"):
        model.act(scan, state, v_ref)


@pytest.mark.parametrize("offset", [0.5, 0.0, float("nan")])
def test_a_beta_offset_below_one_is_refused(offset: float):
    with pytest.raises(ConfigError, match="beta_offset"):
        RefinerParams(beta_offset=offset)
