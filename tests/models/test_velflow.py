"""VelFlow guarantees: invertibility, exact log-det, gradients, sampling shapes and limits."""

from __future__ import annotations

import torch

from cenav.models.encoder import EncoderParams
from cenav.models.expert import ExpertBatch
from cenav.models.velflow import VelFlow, VelFlowParams, coupling_masks

SMALL = VelFlowParams(num_layers=6, hidden=32, encoder=EncoderParams(channels=(4, 4, 4), hidden=32, embed_dim=32))


def _perturbed(params: VelFlowParams = SMALL, seed: int = 0, std: float = 0.3) -> VelFlow:
    """A flow whose zero-initialised output layers are randomised (non-identity transform)."""
    torch.manual_seed(seed)
    flow = VelFlow(params)
    for layer in flow.layers:
        torch.nn.init.normal_(layer.out.weight, std=std)
        torch.nn.init.normal_(layer.out.bias, std=std)
    return flow.double()


def _obs(e: int, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return torch.rand(e, 144, generator=g, dtype=torch.float64) * 4, torch.randn(e, 7, generator=g, dtype=torch.float64)


def test_every_action_dim_is_transformed_and_conditions_others() -> None:
    masks = coupling_masks(12)
    assert (~masks).any(0).all() and masks.any(0).all()
    assert not masks.all(1).any() and masks.any(1).all()


def test_inverse_of_forward_recovers_the_action() -> None:
    flow = _perturbed()
    scan, state = _obs(64)
    ctx = flow.contexts(scan, state)
    u = torch.rand(64, 3, dtype=torch.float64) * 2 - 1
    z, _ = flow.to_base(u, ctx)
    assert (z - u).abs().max() > 1e-2  # the transform is not the identity
    torch.testing.assert_close(flow.from_base(z, ctx), u, atol=1e-9, rtol=0)


def test_log_det_equals_slogdet_of_autograd_jacobian() -> None:
    flow = _perturbed()
    scan, state = _obs(1)
    ctx = flow.contexts(scan, state).detach()
    u = torch.tensor([[0.3, -0.5, 0.7]], dtype=torch.float64)
    jac = torch.autograd.functional.jacobian(lambda v: flow.to_base(v[None], ctx)[0][0], u[0])
    _, ladj = flow.to_base(u, ctx)
    torch.testing.assert_close(ladj[0], torch.linalg.slogdet(jac).logabsdet, atol=1e-9, rtol=0)
    for i, layer in enumerate(flow.layers):  # per-layer transforms expose zuko's API
        y = layer(u, ctx[i])
        torch.testing.assert_close(layer.inverse(y, ctx[i]), u, atol=1e-10, rtol=0)
        j = torch.autograd.functional.jacobian(lambda v, layer=layer, i=i: layer(v[None], ctx[i])[0], u[0])
        torch.testing.assert_close(
            layer.log_abs_det_jacobian(u, y, ctx[i])[0], torch.linalg.slogdet(j).logabsdet
        )


def test_log_prob_integrates_to_one_over_the_action_box() -> None:
    flow = _perturbed(seed=3, std=0.1).float()
    scan, state = _obs(1)
    g = torch.linspace(-6.0, 6.0, 49)
    x = torch.stack(torch.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    with torch.no_grad():
        lp = flow.log_prob(x, scan.float().expand(len(x), -1), state.float().expand(len(x), -1))
    mass = float(lp.exp().sum() * (g[1] - g[0]) ** 3)
    assert 0.9 < mass < 1.05


def test_gradients_reach_every_parameter() -> None:
    flow = _perturbed().float()
    scan, state = _obs(32)
    loss = flow.loss(ExpertBatch(scan.float(), state.float(), torch.rand(32, 3) - 0.5))
    loss.backward()
    for name, p in flow.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


def test_samples_have_shape_e_n_3_within_limits_and_follow_the_generator() -> None:
    flow = _perturbed().float()
    scan, state = _obs(5)
    a = flow.sample(scan.float(), state.float(), n=7, generator=torch.Generator().manual_seed(4))
    b = flow.sample(scan.float(), state.float(), n=7, generator=torch.Generator().manual_seed(4))
    assert a.shape == (5, 7, 3)
    torch.testing.assert_close(a, b)
    lim = torch.tensor([1.5, 1.5, 1.57])
    assert (a.abs() <= lim + 1e-6).all()


def test_one_context_per_row_and_a_broadcast_context_give_the_same_conditioner() -> None:
    """W_i (m*x) + c as one addmm (one context row per x row: training's log_prob, a 1-sample
    draw) equals the GEMM-then-add that broadcasts c over an env's samples (n > 1)."""
    flow = _perturbed(seed=5)
    layer, hidden = flow.layers[0], flow.params.hidden
    x = torch.randn(6, 2, 3, dtype=torch.float64, requires_grad=True)
    ctx = torch.randn(6, 1, hidden, dtype=torch.float64, requires_grad=True)
    t_b, s_b = layer._shift_log_scale(x, ctx)  # (6, 2, 3): c broadcast over 2 samples
    t_1, s_1 = layer._shift_log_scale(x[:, :1], ctx)  # (6, 1, 3): one context per row
    t_2, s_2 = layer._shift_log_scale(x[:, 0], ctx[:, 0])  # (6, 3)
    for t, s in ((t_1[:, 0], s_1[:, 0]), (t_2, s_2)):
        torch.testing.assert_close(t, t_b[:, 0], rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(s, s_b[:, 0], rtol=1e-12, atol=1e-12)
    assert t_b.abs().max() > 1e-3 and s_b.abs().max() > 1e-3
    # gradients to x and to the context (the encoder trains through it) agree too
    g_t, g_s = torch.randn_like(t_2), torch.randn_like(s_2)
    ref = torch.autograd.grad((t_b[:, 0] * g_t + s_b[:, 0] * g_s).sum(), (x, ctx))
    ours = torch.autograd.grad((t_2 * g_t + s_2 * g_s).sum(), (x, ctx))
    for a, b in zip(ours, ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)
    assert ours[1].abs().max() > 1e-6
