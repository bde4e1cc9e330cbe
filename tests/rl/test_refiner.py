"""Refiner networks: Beta action scaling (eq. eq:action_scale) and gradients."""

import torch

from cenav.embodiments.plant import VelocityLimits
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
